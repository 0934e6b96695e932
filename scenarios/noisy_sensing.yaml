# yaml-language-server: $schema=scenario.schema.json
#
# What to look at in rerun (laneless run noisy_sensing, then rerun recordings/noisy_sensing.rrd):
# the "All metrics" time series metrics/noise/y_std_m and metrics/noise/x_std_m (the RMS over the
# cars of the measured std of the gap to the leader and of x, from t = 300 s on) settle onto the
# flat lines metrics/noise/y_predicted_std_m and x_predicted_std_m (the linear prediction); the
# spacing errors under metrics/ stay a few centimetres wide instead of decaying to zero; the road
# view's cars jitter around the ghost boxes; no graph switch and no contact in the event log.
# Try --set sensing.dropout=0.3 (the summary's sensing.dropout gives the measured rate; the
# prediction then includes the re-split weights' moments: about 0.086 m in Y instead of 0.078), or
# --set sensing.noise.position_m=1.
name: noisy_sensing
description: |
  The steady spread of a formation under sensor noise, against the linear prediction. Four levels
  of three cars behind a leader at 10 m/s on a 16 m road (boundary on the left), placed at their
  equilibrium slots, with critically damped real-time gains (b = 2, k = 1, W = 1: a double pole at
  -1 1/s). Every car measures every in-neighbour (the cars of the level ahead or the leader in Y,
  the car to its left or the boundary car in X) with Gaussian white noise of 0.5 m on the position
  and 0.25 m/s on the speed, drawn every tick and independently per edge. The paper's theorems
  assume exact sensing; the linear closed loop with that noise as input predicts each car's steady
  spread (string_stability.formation_noise_covariance on the reduced Laplacian: about 8 cm RMS in
  the gap to the leader and 12 cm in x, larger for cars further from the left wall, which inherit
  their neighbours' noise). laneless run prints the measured spread over the second half of the run
  beside the prediction (the summary's noise section, per car), and the graphs never switch, so
  the prediction's fixed Laplacian holds.
seed: 5
time: {dt_s: 0.05, substeps: 1, duration_s: 600, record_every: 5}
road: {width_m: 16, boundary: left}
car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}
leader: {speed_mps: 10.0}
sensing:
  # Y: the whole level ahead (farthest at sqrt(8^2 + 20^2) = 21.5 m) is in range, two levels ahead
  # (40 m) is not; cars of a level stay within centimetres of each other's y, far outside each
  # other's Y cone (a car 4 m to the side enters it 2.3 m ahead).
  y: {cone_deg: 120, range_m: 30}
  # X: the neighbour 4 m to the left (or the wall) is in range, the level ahead (20 m) is not.
  x: {cone_deg: 180, range_m: 6}
  level_tol_m: 3.0
  noise: {position_m: 0.5, speed_mps: 0.25}
laws:
  W: 1.0
  y: {b: 2.0, k: 1.0, g_m: 20}
  x: {b: 2.0, k: 1.0, g_m: 4}
  split: equal
# At the slots (x = 4, 8, 12 m; levels 20 m apart), no jitter: the spread is the noise's alone.
formation: {levels: 4, per_level: 3, jitter_m: 0, jitter_mps: 0}
expect:
  collisions: 0
  cars_off_road: 0
  min_gap_m: 1.0
  # the measured spread within 15 % of the linear prediction on both axes (seed 5: 5.9 % in Y, 2.8 %
  # in X; one 300 s window's sampling error is about 3 % and 2 %, 1 sigma)
  noise_spread_error: 0.15
  quick: {duration_s: 60, collisions: 0, cars_off_road: 0}
