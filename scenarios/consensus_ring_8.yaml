# yaml-language-server: $schema=scenario.schema.json
name: consensus_ring_8
description: |
  The paper's consensus law (eq. (2), as written: no added term) on a ring of 8
  cars in single file (docs/rings.md). On a ring the Y graph is a cycle and
  the Laplacian's eigenvalues are mu_j = W (1 - exp(-2 pi i j / N)); Ren and
  Atkins' condition for every j != 0 reduces to cot(pi/N) < b sqrt(2W/k),
  which for b 1.2, k 0.4, W 1 holds at 8 cars and fails at 9. The ring is
  N g_y/W long (the condition of a leaderless ring: g_y/W = length/N), so
  the fleet keeps the mean of its initial speeds and only the seeded
  perturbation (jitter) evolves: predicted per-tick rate at dt 0.05 s
  -0.0270 1/s at 8 cars, +0.0293 1/s at 9 (summary ring.spacing_rate_per_s
  measures it; scripts/ring_rates.py prints both).
seed: 5
time: {dt_s: 0.05, substeps: 1, duration_s: 100, record_every: 10}
road: {shape: ring, length_m: 80, width_m: 3.0}
car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}
leader: {speed_mps: 10.0}
sensing:
  y: {cone_deg: 60, range_m: 15}
  x: {cone_deg: 180, range_m: 4}
  level_tol_m: 0.5
laws:
  W: 1.0
  y: {b: 1.2, k: 0.4, g_m: 10}
  x: {b: 1.2, k: 0.36, g_m: 1.5}
formation: {levels: 8, per_level: 1, x_f: [1], jitter_m: 0.1, jitter_mps: 0.05}
expect:
  collisions: 0
  ring: {spacing_rate_per_s: {min: -0.0297, max: -0.0243}}
  quick: {duration_s: 10, collisions: 0}
