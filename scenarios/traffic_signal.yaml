# yaml-language-server: $schema=scenario.schema.json
name: traffic_signal
description: |
  Section V: traffic slowing for a signal. The paper's 16-node example at
  equilibrium; the fictitious leader (A2) sets the formation's speed, so a
  signal is the leader's speed v0 ramping down to 0 over 300 s from t = 200 s,
  standing still until t = 1200 s, and ramping back to 1 m/s over 300 s.
  Theorem 5.1 (and 3.1 for each constant v0) claims the spacing is kept:
  every car follows v0 and the level gap returns to g_y/W = 50 m. The model
  gives: during each ramp the levels lag (the ramp is a disturbance of
  slope 1/300 m/s^2; the gap error peaks at ~1.8 m at the last level),
  the formation comes to a stop 50 m apart, and after the ramps the gap error
  settles within 1 % of g_y/W (~800 s after each ramp starts). The graphs do
  not change (no switch), no contact. In the viewer: the leader's speed in
  the speeds panel ramps down and up, the boxes stop and restart, the level
  gap error rises during each ramp and decays.
seed: 17
time: {dt_s: 0.1, substeps: 1, duration_s: 4000, record_every: 50}
road: {width_m: 120, boundary: left}
car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}
leader: {speed_mps: 1.0}
sensing:
  y: {cone_deg: 120, range_m: 90}
  x: {cone_deg: 180, range_m: 45}
  level_tol_m: 12.0
laws:
  W: 1.0
  y: {b: 0.4, k: 0.001, g_m: 50}
  x: {b: 0.4, k: 0.001, g_m: 30}
  split: equal
formation:
  levels: 4
  per_level: 3
  x_f: [1, 2, 3]
  jitter_m: 0.0
  jitter_mps: 0.0
expect:
  collisions: 0
  min_gap_m: 20
  max_lateral_error_m: 0.3
  max_level_gap_error_m: 0.5
  quick: {duration_s: 300, collisions: 0, min_gap_m: 20}
events:
  - {at_s: 200, action: set_leader_speed, speed_mps: 0.0, ramp_s: 300}
  - {at_s: 1200, action: set_leader_speed, speed_mps: 1.0, ramp_s: 300}
