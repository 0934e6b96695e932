# yaml-language-server: $schema=scenario.schema.json
name: reaction_delay_base
description: |
  The base of the reaction-delay sweeps (reaction_delay.sweep.yaml,
  reaction_delay_fast.sweep.yaml): the paper's gains (b = 0.4, k = 0.001 on
  both axes, W = 1, dt = 0.1 s) on the paper's road, with one car behind the
  leader beside the left boundary, started 5 m behind its slot and 5 m left
  of it. With one car each axis has one mode, mu = W (the car tracks the
  leader in Y and the boundary car B1 in X), so a reaction delay tau acts on
  exactly the mode that sandbox/model/delay.py analyses:
  s^2 + mu (b s + k) e^{-s tau} = 0 is stable for tau < tau_max = 3.911 s
  (continuous) and the sampled system for d <= 38 ticks (3.8 s). A formation
  of several levels chains that mode from level to level (the reduced
  Laplacian is lower triangular with a repeated eigenvalue), so near the
  margin its errors grow like t^(levels-1) e^{s t} for a while even when
  Re s < 0, and a finite run cannot tell that from instability: the single
  car is the clean measurement of the margin. Without a delay the slow mode
  (about -k/b = -0.0025 1/s) settles in about 1,600 s of this file's
  2,000 s; the paper-gains sweep cuts runs to 1,500 s, the fast one (dt =
  0.05 s) to 120 s. In the viewer: with a delay past the
  margin the car swings around its slot ever wider, laterally until it
  touches the wall.
seed: 1
time: {dt_s: 0.1, substeps: 1, duration_s: 2000, record_every: 50}
road: {width_m: 120, boundary: left}
car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}
leader: {speed_mps: 1.0, y_m: 59.5}
sensing:
  y: {cone_deg: 120, range_m: 90}
  x: {cone_deg: 180, range_m: 45}
  level_tol_m: 12.0
laws:
  W: 1.0
  y: {b: 0.4, k: 0.001, g_m: 50}
  x: {b: 0.4, k: 0.001, g_m: 30}
  split: equal
# The slot is y = leader - g_y/W = 9.5 m, x = g_x x_f = 30 m: the car starts 5 m behind and 5 m left.
cars:
  - {id: 2, x_m: 25.0, y_m: 4.5, vx_mps: 0, vy_mps: 1.0, x_f: 1}
expect:
  # Without a delay: no contact; the car settles onto its slot (5 m off at the start, 0.03 m at 2,000 s).
  collisions: 0
  cars_off_road: 0
  quick: {duration_s: 200, collisions: 0, cars_off_road: 0}
