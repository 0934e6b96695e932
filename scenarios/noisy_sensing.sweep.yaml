name: noisy_sensing
description: |
  The steady spread of noisy_sensing.yaml's formation (four levels of three cars behind a leader at
  10 m/s, at their slots, critically damped real-time gains b = 2, k = 1, W = 1, dt = 0.05 s)
  against the position noise sensing.noise.position_m = 0, 0.25, 0.5, 1 and 2 m, the speed noise
  fixed at the base's 0.25 m/s. Predicted (sandbox/sweep/noise_spread.py, from the base's initial
  graphs as laneless analyze senses them, independently of the runs' own monitor): each car's
  variance is sigma_p^2 A_i + sigma_v^2 B_i (B_i = 4 A_i: b^2/k^2), the RMS over the cars
  sqrt(0.012055 sigma_p^2 + 0.048218 sigma_v^2) in the Y gap to the leader and
  sqrt(0.028275 sigma_p^2 + 0.11310 sigma_v^2) in x: 5.49 cm / 8.41 cm at 0 m, 7.76 / 11.9 cm at
  0.5 m, 22.6 / 34.7 cm at 2 m. Each run is 1,200 s and measured over its second half (12,000
  ticks): the sampling error of one run's RMS std is then about 2.8 % in Y and 2.0 % in X (1 sigma,
  from the model's autocovariance; the cars of a level share their noise from the level ahead, so Y
  has fewer independent samples), and the window's mean removed biases it by -0.3 %. Every level
  runs the same seed, and each edge's noise is one unit Gaussian scaled by hypot(k sigma_p, b sigma_v):
  in a linear loop the measured/predicted ratio is one number at every level, this realisation's
  sampling error. Measured (seed 5): 0.926 in Y and 0.969 in X at every level to 11 digits (the
  spread scales with the noise exactly as predicted: 5.08 / 8.15 cm at 0 m, 7.19 / 11.5 cm at
  0.5 m, 21.0 / 33.6 cm at 2 m); over nine seeds of 1,200 s the Y ratio averages 0.975 (std 0.026,
  0.926 to 1.002) and the X ratio 0.998 (std 0.030, 0.969 to 1.052). No graph switch, no contact,
  smallest car-car gap 1.2 m at 2 m of noise. 5 variants, 35 to 45 s on 2 cores.
  `laneless sweep-plot recordings/sweeps/noisy_sensing` draws RESULTS/noise_spread.png.
scenario: noisy_sensing.yaml
set:
  time.duration_s: 1200
  time.record_every: 100
grid:
  sensing.noise.position_m: [0, 0.25, 0.5, 1.0, 2.0]
measure:
  - noise.axes.y.measured_std_m
  - noise.axes.y.predicted_std_m
  - noise.axes.x.measured_std_m
  - noise.axes.x.predicted_std_m
  - noise.axes.y.graph_switches_in_window
  - noise.axes.x.graph_switches_in_window
  - collisions.car_car
  - collisions.car_wall
  - min_gap_m
results:
  dir: recordings/sweeps/noisy_sensing
  format: csv
  record: false
