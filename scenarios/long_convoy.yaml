# yaml-language-server: $schema=scenario.schema.json
#
# String stability measured against the prediction. One car per level, so the level-to-level
# transfer is exactly T(s) = W(bs+k)/(s^2+W(bs+k)) of sandbox/model/string_stability.py (S1), or
# on the per-tick map the run integrates T(z) (S3). Gains b = 1.2, k = 0.1, W = 1, dt = 0.05 s:
#   predicted peak gain per level  continuous 1.05169 (at 0.1760 rad/s), sampled 1.05251 (0.1794 rad/s)
#   predicted amplification after 50 levels  continuous 12.43, sampled 12.92 (peak**50)
# The disturbance: the leader's speed 10 m/s + 0.6 m/s sin(w t), w = 2 pi / 35.4 s = 0.1775 rad/s
# (next to both peaks; |T| there: continuous 1.05169, sampled 1.05250), from t = 5 s to the end,
# its amplitude ramped in over the first period (an abrupt start excites every frequency), drawn as
# 12 linear set_leader_speed ramps of 2.95 s (59 ticks) per period (the events have no sinusoid; the
# piecewise-linear wave's harmonics at 11w and 13w have |T| << 1 and die out within a few levels).
# The gap error of level l is (1 - T) T^(l-1) times the leader's position wave: predicted steady
# amplitude 0.477 m at level 1 and 0.477 * 1.0525^49 = 5.86 m at level 50 (sampled map) for a pure
# sinusoid; the piecewise-linear wave's fundamental is sinc^2(pi/12) = 0.977 of it: 0.466 m, 5.72 m. A linear
# simulation of the same tick map with this exact leader input gives peak-over-time gap errors
# 0.47 m (level 1) and 5.7 m (level 50), geometric-mean ratio per level 1.0523 (the ramp-in transient
# and the harmonics lower it by 2e-4 against the sampled 1.05251; continuous 1.05169 is 6e-4 below).
# Gaps: 30 m (g_y/W); the car ahead is at most 30 + 6 = 36 m away, the car two levels ahead at least
# 60 - 12 = 48 m, so a Y range of 42 m keeps the graph one chain (no switch); bodies stay >= 19 m apart.
# Measured (laneless run, 200 s, about 6 s wall): peak gap error 0.471 m at level 1, 5.733 m at level 50,
# geometric-mean ratio 1.05234 per level, x12.18 over the 49 transfers; speeds of the last car 2.4 to
# 17.6 m/s; 0 contacts, 0 graph switches, closest bodies 19.8 m.
name: long_convoy
description: |
  String stability, measured against the prediction: 50 levels of one car each
  (boundary nodes 1, 3, ..., 99; cars 2, 4, ..., 100) in one line 30 m apart
  behind a leader at 10 m/s, started exactly at equilibrium (no jitter). From
  t = 5 s the leader's speed oscillates by 0.6 m/s with a period of 35.4 s,
  next to the peak of the level-to-level transfer T(s) = W(bs+k)/(s^2+W(bs+k))
  (gains b = 1.2, k = 0.1, W = 1), as twelve linear set_leader_speed ramps per
  period, ramped in over the first one. The paper proves asymptotic stability
  (Theorem 3.1) but says nothing about how a disturbance travels down the
  string: the peak of |T| is 1.0517 per level (1.0525 on the per-tick map the
  sandbox integrates), above 1 for every k > 0, so every level's gap error is
  about 5 % larger than the one ahead's: 12.4 (12.9) times larger after 50
  levels (laneless analyze prints both). Measured (the summary's
  string_stability, the figures' error_vs_level.png): the peak gap error grows
  from about 0.47 m at level 1 to about 5.7 m at level 50, a ratio of about
  1.052 per level, with no contact and no graph switch. In the viewer: the
  speed wave grows as it runs down the convoy: the leader swings by +-0.6
  m/s, the last car between about 2.4 and 17.6 m/s; metrics/string/ shows
  the first and the last level's gap errors.
seed: 1
time: {dt_s: 0.05, substeps: 1, duration_s: 200, record_every: 10}
road: {width_m: 8, boundary: left}
car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}
leader: {speed_mps: 10.0}
sensing:
  # Y: the car ahead (30 m +- 6 m) is in range, the one two levels ahead (>= 48 m) is not.
  y: {cone_deg: 120, range_m: 42}
  # X: the boundary car at the left wall (4 m) is in range, the car ahead is not.
  x: {cone_deg: 180, range_m: 6}
laws:
  W: 1.0
  y: {b: 1.2, k: 0.1, g_m: 30}
  x: {b: 1.2, k: 0.1, g_m: 4}
  split: equal
formation:
  levels: 50
  per_level: 1
  x_f: [1]
  jitter_m: 0
  jitter_mps: 0
# v0(t) = 10 + 0.6 min(1, (t - 5)/35.4) sin(2 pi (t - 5)/35.4), through its values every 2.95 s.
events:
  - {at_s: 5.00, action: set_leader_speed, speed_mps: 10.0250, ramp_s: 2.95}
  - {at_s: 7.95, action: set_leader_speed, speed_mps: 10.0866, ramp_s: 2.95}
  - {at_s: 10.90, action: set_leader_speed, speed_mps: 10.1500, ramp_s: 2.95}
  - {at_s: 13.85, action: set_leader_speed, speed_mps: 10.1732, ramp_s: 2.95}
  - {at_s: 16.80, action: set_leader_speed, speed_mps: 10.1250, ramp_s: 2.95}
  - {at_s: 19.75, action: set_leader_speed, speed_mps: 10.0000, ramp_s: 2.95}
  - {at_s: 22.70, action: set_leader_speed, speed_mps: 9.8250, ramp_s: 2.95}
  - {at_s: 25.65, action: set_leader_speed, speed_mps: 9.6536, ramp_s: 2.95}
  - {at_s: 28.60, action: set_leader_speed, speed_mps: 9.5500, ramp_s: 2.95}
  - {at_s: 31.55, action: set_leader_speed, speed_mps: 9.5670, ramp_s: 2.95}
  - {at_s: 34.50, action: set_leader_speed, speed_mps: 9.7250, ramp_s: 2.95}
  - {at_s: 37.45, action: set_leader_speed, speed_mps: 10.0000, ramp_s: 2.95}
  - {at_s: 40.40, action: set_leader_speed, speed_mps: 10.3000, ramp_s: 2.95}
  - {at_s: 43.35, action: set_leader_speed, speed_mps: 10.5196, ramp_s: 2.95}
  - {at_s: 46.30, action: set_leader_speed, speed_mps: 10.6000, ramp_s: 2.95}
  - {at_s: 49.25, action: set_leader_speed, speed_mps: 10.5196, ramp_s: 2.95}
  - {at_s: 52.20, action: set_leader_speed, speed_mps: 10.3000, ramp_s: 2.95}
  - {at_s: 55.15, action: set_leader_speed, speed_mps: 10.0000, ramp_s: 2.95}
  - {at_s: 58.10, action: set_leader_speed, speed_mps: 9.7000, ramp_s: 2.95}
  - {at_s: 61.05, action: set_leader_speed, speed_mps: 9.4804, ramp_s: 2.95}
  - {at_s: 64.00, action: set_leader_speed, speed_mps: 9.4000, ramp_s: 2.95}
  - {at_s: 66.95, action: set_leader_speed, speed_mps: 9.4804, ramp_s: 2.95}
  - {at_s: 69.90, action: set_leader_speed, speed_mps: 9.7000, ramp_s: 2.95}
  - {at_s: 72.85, action: set_leader_speed, speed_mps: 10.0000, ramp_s: 2.95}
  - {at_s: 75.80, action: set_leader_speed, speed_mps: 10.3000, ramp_s: 2.95}
  - {at_s: 78.75, action: set_leader_speed, speed_mps: 10.5196, ramp_s: 2.95}
  - {at_s: 81.70, action: set_leader_speed, speed_mps: 10.6000, ramp_s: 2.95}
  - {at_s: 84.65, action: set_leader_speed, speed_mps: 10.5196, ramp_s: 2.95}
  - {at_s: 87.60, action: set_leader_speed, speed_mps: 10.3000, ramp_s: 2.95}
  - {at_s: 90.55, action: set_leader_speed, speed_mps: 10.0000, ramp_s: 2.95}
  - {at_s: 93.50, action: set_leader_speed, speed_mps: 9.7000, ramp_s: 2.95}
  - {at_s: 96.45, action: set_leader_speed, speed_mps: 9.4804, ramp_s: 2.95}
  - {at_s: 99.40, action: set_leader_speed, speed_mps: 9.4000, ramp_s: 2.95}
  - {at_s: 102.35, action: set_leader_speed, speed_mps: 9.4804, ramp_s: 2.95}
  - {at_s: 105.30, action: set_leader_speed, speed_mps: 9.7000, ramp_s: 2.95}
  - {at_s: 108.25, action: set_leader_speed, speed_mps: 10.0000, ramp_s: 2.95}
  - {at_s: 111.20, action: set_leader_speed, speed_mps: 10.3000, ramp_s: 2.95}
  - {at_s: 114.15, action: set_leader_speed, speed_mps: 10.5196, ramp_s: 2.95}
  - {at_s: 117.10, action: set_leader_speed, speed_mps: 10.6000, ramp_s: 2.95}
  - {at_s: 120.05, action: set_leader_speed, speed_mps: 10.5196, ramp_s: 2.95}
  - {at_s: 123.00, action: set_leader_speed, speed_mps: 10.3000, ramp_s: 2.95}
  - {at_s: 125.95, action: set_leader_speed, speed_mps: 10.0000, ramp_s: 2.95}
  - {at_s: 128.90, action: set_leader_speed, speed_mps: 9.7000, ramp_s: 2.95}
  - {at_s: 131.85, action: set_leader_speed, speed_mps: 9.4804, ramp_s: 2.95}
  - {at_s: 134.80, action: set_leader_speed, speed_mps: 9.4000, ramp_s: 2.95}
  - {at_s: 137.75, action: set_leader_speed, speed_mps: 9.4804, ramp_s: 2.95}
  - {at_s: 140.70, action: set_leader_speed, speed_mps: 9.7000, ramp_s: 2.95}
  - {at_s: 143.65, action: set_leader_speed, speed_mps: 10.0000, ramp_s: 2.95}
  - {at_s: 146.60, action: set_leader_speed, speed_mps: 10.3000, ramp_s: 2.95}
  - {at_s: 149.55, action: set_leader_speed, speed_mps: 10.5196, ramp_s: 2.95}
  - {at_s: 152.50, action: set_leader_speed, speed_mps: 10.6000, ramp_s: 2.95}
  - {at_s: 155.45, action: set_leader_speed, speed_mps: 10.5196, ramp_s: 2.95}
  - {at_s: 158.40, action: set_leader_speed, speed_mps: 10.3000, ramp_s: 2.95}
  - {at_s: 161.35, action: set_leader_speed, speed_mps: 10.0000, ramp_s: 2.95}
  - {at_s: 164.30, action: set_leader_speed, speed_mps: 9.7000, ramp_s: 2.95}
  - {at_s: 167.25, action: set_leader_speed, speed_mps: 9.4804, ramp_s: 2.95}
  - {at_s: 170.20, action: set_leader_speed, speed_mps: 9.4000, ramp_s: 2.95}
  - {at_s: 173.15, action: set_leader_speed, speed_mps: 9.4804, ramp_s: 2.95}
  - {at_s: 176.10, action: set_leader_speed, speed_mps: 9.7000, ramp_s: 2.95}
  - {at_s: 179.05, action: set_leader_speed, speed_mps: 10.0000, ramp_s: 2.95}
  - {at_s: 182.00, action: set_leader_speed, speed_mps: 10.3000, ramp_s: 2.95}
  - {at_s: 184.95, action: set_leader_speed, speed_mps: 10.5196, ramp_s: 2.95}
  - {at_s: 187.90, action: set_leader_speed, speed_mps: 10.6000, ramp_s: 2.95}
  - {at_s: 190.85, action: set_leader_speed, speed_mps: 10.5196, ramp_s: 2.95}
  - {at_s: 193.80, action: set_leader_speed, speed_mps: 10.3000, ramp_s: 2.95}
  - {at_s: 196.75, action: set_leader_speed, speed_mps: 10.0000, ramp_s: 2.95}
expect:
  collisions: 0
  cars_off_road: 0
  min_gap_m: 15
  # the measured growth per level within 0.5 % of the predicted sampled peak gain (measured 0.02 %)
  string_gain_error: 0.005
  quick: {duration_s: 60, collisions: 0, min_gap_m: 15}
