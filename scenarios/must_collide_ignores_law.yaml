# yaml-language-server: $schema=scenario.schema.json
name: must_collide_ignores_law
description: |
  Detector test: two cars that ignore the law. Car 3 drives straight at 3 m/s
  (the others keep the leader's 1 m/s) into car 1 from behind; car 4 drifts
  right at 0.8 m/s into the right wall. Each contact begins once and lasts:
  the check expects exactly one car-car and one car-wall contact, no car off
  the road, and the bodies never sinking into each other deeper than
  pymunk's collision slop.
seed: 1
time: {dt_s: 0.1, substeps: 1, duration_s: 40, record_every: 5}
road: {width_m: 30, boundary: left}
leader: {speed_mps: 1.0}
sensing:
  y: {cone_deg: 120, range_m: 40}
  x: {cone_deg: 180, range_m: 15}
  level_tol_m: 2.0
laws:
  W: 1.0
  y: {b: 0.8, k: 0.05, g_m: 15}
  x: {b: 0.8, k: 0.05, g_m: 10}
cars:
  - {id: 1, x_m: 10, y_m: 50, vy_mps: 1, x_f: 1}
  - {id: 2, x_m: 20, y_m: 50, vy_mps: 1, x_f: 2}
  - {id: 3, x_m: 10, y_m: 20, vy_mps: 3, ignores_law: true}
  - {id: 4, x_m: 20, y_m: 20, vx_mps: 0.8, vy_mps: 1, ignores_law: true}
expect:
  # Car 3 meets car 1 at t ~ 12.8 s and car 4 the right wall at t ~ 11.4 s;
  # both contacts last to the end (one begin each).
  collisions: {car_car: 1, car_wall: 1, car_obstacle: 0}
  cars_off_road: 0
  # Pressed bodies sink into each other by pymunk's collision slop (0.1 m), no more.
  max_penetration_m: 0.15
  min_gap_m: -0.15
  min_wall_gap_m: -0.15
