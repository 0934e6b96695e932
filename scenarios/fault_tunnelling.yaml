# yaml-language-server: $schema=scenario.schema.json
name: fault_tunnelling
description: |
  Guard test: car 2 ignores the law and drives left at 100 m/s (10 m per
  tick, more than the 4 m wall plus its own 1.8 m width), so pymunk never
  sees it touch the left wall: it tunnels through between ticks 495 and 496.
  The reliability guard stops the run at tick 496 with an error naming the
  car; the recording holds everything up to then. The leader's 5 m/s raises
  the speed guard's bound to 120 m/s so that this car trips the tunnelling
  guard, not the speed one.
seed: 1
time: {dt_s: 0.1, substeps: 1, duration_s: 60, record_every: 5}
road: {width_m: 6000, boundary: left}
leader: {speed_mps: 5.0}
laws:
  W: 1.0
  y: {b: 0.8, k: 0.05, g_m: 15}
  x: {b: 0.8, k: 0.05, g_m: 10}
cars:
  - {id: 1, x_m: 10, y_m: 50, vy_mps: 5, x_f: 1}
  - {id: 2, x_m: 4955, y_m: 20, vx_mps: -100, vy_mps: 5, ignores_law: true}
expect:
  status: fault
  cars_off_road: 1
  collisions: 0
