# yaml-language-server: $schema=scenario.schema.json
# The stable variant of scenarios/sugiyama_ring.yaml: the same ring, cars and perturbation, IDM's maximum
# acceleration a doubled (2 m/s^2 instead of Flow's 1 m/s^2; the other parameters Flow's, as cited there).
# The equilibrium speed is unchanged (a does not enter it); the ring's linearisation at its discrete wave
# numbers is stable (slowest rate -0.0097 1/s per tick at dt 0.1 s, -0.013 continuous, scripts/ring_rates.py),
# so the perturbation dies out.
name: sugiyama_ring_stable
description: |
  Sugiyama's ring (scenarios/sugiyama_ring.yaml) with IDM parameters the
  ring's linear analysis calls stable: a = 2 m/s^2 instead of 1. Same 22 cars,
  230 m, same seeded perturbation: the cars stay in free flow (no car falls
  below a third of the initial speed, ring.min_speed_mps) and the spacing
  error decays (ring.spacing_rate_per_s < 0).
seed: 1
time: {dt_s: 0.1, substeps: 1, duration_s: 300, record_every: 5}
road: {shape: ring, length_m: 230, width_m: 3.0}
car: {length_m: 5.0, width_m: 1.8, mass_kg: 1200}
leader: {speed_mps: 3.454}  # the formation's initial speed: IDM's equilibrium at a 5.45 m gap
sensing:
  y: {cone_deg: 60, range_m: 50}
  x: {cone_deg: 180, range_m: 4}
  level_tol_m: 0.5
laws:
  W: 1.0
  y: {b: 1.2, k: 0.36, g_m: 10.454545454545455, model: idm,
      params: {v0: 30.0, T: 1.0, s0: 2.0, a: 2.0, b: 1.5, delta: 4}}
  x: {b: 1.2, k: 0.36, g_m: 1.5}
formation: {levels: 22, per_level: 1, x_f: [1], jitter_m: 0.5, jitter_mps: 0.1}
expect:
  collisions: 0
  ring:
    min_speed_mps: {min: 1.2}
    min_arc_gap_m: {min: 2.0}
    spacing_rate_per_s: {max: 0}
  quick: {duration_s: 20, collisions: 0, ring: {min_speed_mps: {min: 2.5}}}
