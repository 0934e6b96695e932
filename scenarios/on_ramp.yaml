# yaml-language-server: $schema=scenario.schema.json
name: on_ramp
description: |
  An on-ramp (issue 23, docs/ramps.md). A 12 m road (g_x = 4 m, slots at
  x = 2, 6 and 10 m) carries Poisson traffic at 1,200 veh/h entering at
  y = 0; a 4 m ramp lane on the right, from y = 100 m behind a separating
  wall that ends at the merge point y = 300 m, feeds 600 veh/h more. The
  ramp's outer wall closes in over a 150 m taper. Ramp cars cannot sense the
  road's cars through the separating wall; past its end they see each other
  as anywhere, and a merging car steers (its x_f, as set_x_f would set it) to
  x = 10 m, the road's right-hand slot, without lanes. Loops: upstream of the
  ramp (80 m), in the taper (350 m) and downstream (550 m); the exit is at
  700 m. Above the merge's capacity: --set demand.1.rate_veh_per_h=3000.
seed: 5
time: {dt_s: 0.05, substeps: 1, duration_s: 150, record_every: 10}
road:
  width_m: 12
  length_m: 700
  boundary: both
  ramps:
    - {name: ramp_in, kind: on, side: right, from_y_m: 100, merge_y_m: 300, taper_m: 150, width_m: 4}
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
  - {rate_veh_per_h: 1200, headway: poisson, speed_mps: 15, x_m: [2, 6, 10]}
  - {rate_veh_per_h: 600, headway: poisson, speed_mps: 15, entry: ramp_in}
detectors:
  - {name: upstream, kind: loop, y_m: 80, interval_s: 30}
  - {name: merge, kind: loop, y_m: 350, interval_s: 30}
  - {name: downstream, kind: loop, y_m: 550, interval_s: 30}
expect:
  status: completed
  collisions: 0
  cars_off_road: 0
  detectors:
    # 1,200 veh/h on the road, 600 more from the ramp; the whole run's flows include the empty first
    # 5-37 s before the first cars reach each loop.
    upstream: {min_flow_veh_per_h: 1000, max_flow_veh_per_h: 1800, min_mean_speed_mps: 14}
    merge: {min_flow_veh_per_h: 1300, max_flow_veh_per_h: 2400, min_mean_speed_mps: 13}
    downstream: {min_flow_veh_per_h: 1200, max_flow_veh_per_h: 2400, min_mean_speed_mps: 14}
  quick:
    duration_s: 60
    collisions: 0
