# yaml-language-server: $schema=scenario.schema.json
name: open_road
description: |
  An open road that starts empty (issue 22). Poisson traffic at 2,700 veh/h
  enters at y = 0 at 15 m/s in three lateral slots (x = 4, 8, 12 m on a 16 m
  road, g_x = 4 m) wherever the paper's spacing g_y/W = 20 m allows, and leaves
  past the exit at y = 600 m. A car that senses nobody ahead is a head car and
  follows a virtual leader g_y/W ahead of it at the free speed 15 m/s (the
  leader's speed), so eq. (2) gives it b W (v_free - v). The road's capacity
  with this law is m W v_free / g_y = 8,100 veh/h (docs/open-roads.md): this
  demand is a third of it. A loop at 400 m and a section from 200 to 500 m
  measure flow, speed and density per minute.
seed: 3
time: {dt_s: 0.05, substeps: 1, duration_s: 300, record_every: 10}
road: {width_m: 16, length_m: 600}
leader: {speed_mps: 15.0}
sensing:
  y: {cone_deg: 120, range_m: 30}
  x: {cone_deg: 180, range_m: 6}
  level_tol_m: 3.0
laws:
  W: 1.0
  y: {b: 1.2, k: 0.36, g_m: 20}
  x: {b: 1.2, k: 0.36, g_m: 4}
demand:
  - {rate_veh_per_h: 2700, headway: poisson, speed_mps: 15, x_m: [4, 8, 12]}
detectors:
  - {name: loop_400, kind: loop, y_m: 400, interval_s: 60}
  - {name: mid, kind: section, from_y_m: 200, to_y_m: 500, interval_s: 60}
expect:
  status: completed
  collisions: 0
  cars_off_road: 0
  cars_without_head: 0    # every entering car has a path to a head (the live theory per component)
  detectors:
    # 2,700 veh/h demanded; the whole run's figures include the first 27 s before anyone reaches the loop.
    loop_400: {min_flow_veh_per_h: 1900, max_flow_veh_per_h: 2700, min_mean_speed_mps: 14.5}
    mid: {min_mean_speed_mps: 14.5}
  quick:
    duration_s: 60
    collisions: 0
