# yaml-language-server: $schema=scenario.schema.json
name: off_ramp
description: |
  An off-ramp (issue 23, docs/ramps.md). A 12 m road (g_x = 4 m, slots at
  x = 2, 6 and 10 m) carries Poisson traffic at 1,500 veh/h entering at
  y = 0; each car is given the exit ramp_out with probability 0.3 (drawn from
  the source's own seeded stream). From 200 m before the diverge (y = 200 m)
  an exiting car's lateral target becomes x = 10 m, the right-hand slot, as a
  set_x_f event would set it; level with the opening (y = 400 to 520 m, where
  the road's right wall is absent and the ramp's outer wall diverges) its
  target is the ramp lane's centre, and it leaves once its body is wholly past
  the road's wall line. Loops upstream (150 m), in the diverge (460 m) and
  downstream (600 m); the road's exit is at 700 m.
seed: 7
time: {dt_s: 0.05, substeps: 1, duration_s: 150, record_every: 10}
road:
  width_m: 12
  length_m: 700
  boundary: both
  ramps:
    - {name: ramp_out, kind: off, side: right, diverge_y_m: 400, taper_m: 120, width_m: 4, announce_m: 200}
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
  - {rate_veh_per_h: 1500, headway: poisson, speed_mps: 15, x_m: [2, 6, 10], exit: ramp_out, exit_share: 0.3}
detectors:
  - {name: upstream, kind: loop, y_m: 150, interval_s: 30}
  - {name: diverge, kind: loop, y_m: 460, interval_s: 30}
  - {name: downstream, kind: loop, y_m: 600, interval_s: 30}
expect:
  status: completed
  collisions: 0
  cars_off_road: 0
  detectors:
    # 1,500 veh/h in, 30 % of it leaving by ramp_out between the diverge and downstream loops.
    upstream: {min_flow_veh_per_h: 1000, max_flow_veh_per_h: 1900, min_mean_speed_mps: 14}
    diverge: {min_flow_veh_per_h: 800, max_flow_veh_per_h: 1900, min_mean_speed_mps: 14}
    downstream: {min_flow_veh_per_h: 500, max_flow_veh_per_h: 1300, min_mean_speed_mps: 14}
  quick:
    duration_s: 60
    collisions: 0
