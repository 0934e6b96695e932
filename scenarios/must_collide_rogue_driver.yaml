# yaml-language-server: $schema=scenario.schema.json
name: must_collide_rogue_driver
description: |
  Detector test: a rogue driver steers into its neighbour. Cars 1 and 2 drive
  side by side, 10 m apart (x_f = 1 and 2, g_x = 10 m). At t = 5 s car 2
  alone sets its x_f to 1, the same slot as car 1: its lateral law now aims
  at car 1's own x, so it drives into car 1's side and keeps pressing (car 1
  holds its slot from the wall). Car 3 follows the pair one level behind and
  is never touched. The check expects exactly one car-car contact (it begins
  once and lasts), none with the walls, and pymunk keeping the pressed
  bodies within its collision slop.
seed: 1
time: {dt_s: 0.1, substeps: 1, duration_s: 60, record_every: 5}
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
  - {id: 3, x_m: 10, y_m: 35, vy_mps: 1, x_f: 1}
events:
  - {at_s: 5, action: set_x_f, cars: [2], x_f: [1.0]}
expect:
  collisions: {car_car: 1, car_wall: 0, car_obstacle: 0}
  cars_off_road: 0
  max_penetration_m: 0.15
  min_gap_m: -0.15
  min_wall_gap_m: 5
