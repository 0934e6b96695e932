# yaml-language-server: $schema=scenario.schema.json
name: bottleneck
description: |
  A lane drop on an open road (issue 22). open_road's road (16 m, three
  lateral slots x = 4, 8, 12 m, g_x = 4 m, g_y/W = 20 m, 15 m/s) narrows:
  the right wall tapers from x = 16 m at y = 500 m to x = 10 m at y = 560 m
  and stays there to the exit at 900 m, so the third slot ends at y = 526 m
  (its car would come within 0.5 m of the wall). A car in it moves to the
  middle slot when no car is within 10 m of it there, and brakes for a stop
  line before the end until then (docs/open-roads.md). Poisson demand of
  7,000 veh/h is above the narrow road's capacity (two slots: at most
  2 W v_free / g_y = 5,400 veh/h), so a queue forms upstream of the drop
  (the section from 300 to 500 m: density up, speed down), the loops at and
  past the drop level off at the bottleneck's capacity, and the entry's
  backlog grows.
seed: 5
time: {dt_s: 0.05, substeps: 1, duration_s: 300, record_every: 20}
road:
  width_m: 16
  length_m: 900
  right: [[500, 16], [560, 10]]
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
  - {rate_veh_per_h: 7000, headway: poisson, speed_mps: 15, x_m: [4, 8, 12]}
detectors:
  - {name: up_loop, kind: loop, y_m: 250, interval_s: 30}
  - {name: drop_loop, kind: loop, y_m: 560, interval_s: 30}
  - {name: down_loop, kind: loop, y_m: 800, interval_s: 30}
  - {name: upstream, kind: section, from_y_m: 300, to_y_m: 500, interval_s: 30}
  - {name: downstream, kind: section, from_y_m: 600, to_y_m: 850, interval_s: 30}
expect:
  status: completed
  cars_off_road: 0
  # The paper's law spaces each car from the weighted mean of every car in its Y cone, which in a merging
  # queue leaves some cars closer than a body length: measured 81 car-car contacts (docs/open-roads.md), the
  # deepest 0.67 m; no car within 0.22 m of a wall.
  max_penetration_m: 1.0
  min_wall_gap_m: 0.1
  detectors:
    # 7,000 veh/h demanded; the drop lets through about 1,500 veh/h (the whole run, the first 40 s empty).
    drop_loop: {min_flow_veh_per_h: 800, max_flow_veh_per_h: 2500}
    down_loop: {min_flow_veh_per_h: 800, max_flow_veh_per_h: 2500, min_mean_speed_mps: 13.5}
    downstream: {min_mean_speed_mps: 13.5}
  quick:
    duration_s: 60
