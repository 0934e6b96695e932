# yaml-language-server: $schema=scenario.schema.json
# Sugiyama et al., "Traffic jams without bottlenecks - experimental evidence for the physical mechanism of the
# formation of a jam", New J. Phys. 10, 033001 (2008): 22 cars on a 230 m circuit, a stop-and-go wave with no
# bottleneck, running backwards at about 20 km/h.
# IDM parameters: those of Flow's reproduction of the experiment (Wu, Kreidieh, Parvate, Vinitsky and Bayen,
# "Flow: A Modular Learning Framework for Mixed Autonomy Traffic", IEEE Trans. Robotics 38(2), 2022,
# arXiv:1710.05465; its examples' sugiyama ring: 22 IDM cars of 5 m on a 230 m ring, IDMController's defaults
# v0 30 m/s, T 1 s, a 1 m/s^2, b 1.5 m/s^2, delta 4, s0 2 m). docs/rings.md compares the figures.
name: sugiyama_ring
description: |
  Sugiyama's experiment (New J. Phys. 10, 033001, 2008) on a ring road
  (docs/rings.md): 22 cars of 5 m in single file on a 230 m ring 3 m wide,
  following the car ahead with the Intelligent Driver Model (Flow's
  parameters, cited in the file's header). They start evenly spaced at the
  ring's equilibrium speed (3.45 m/s for a 5.45 m gap) with a small seeded
  perturbation (formation jitter 0.5 m, 0.1 m/s). The ring's linearisation is
  unstable for these parameters (growth +0.026 1/s per tick at the longest
  wave, +0.023 continuous;
  scripts/ring_rates.py), so the perturbation grows into a stop-and-go wave
  with no bottleneck. `laneless check` reports (summary ring): when the jam
  forms (first car below a third of the initial speed, ring.jam_time_s), the
  wave's speed against the ground (ring.wave_speed_kmh, negative: backwards;
  experiment about -20 km/h), the mean speed and its spread over the fit
  window. Measured: jam at 183 s, wave -14.8 km/h, mean 2.24 m/s, spread
  2.43 m/s.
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
  # b, k, g_m are the consensus law's (unused by IDM); g_m = 230 / 22.
  y: {b: 1.2, k: 0.36, g_m: 10.454545454545455, model: idm,
      params: {v0: 30.0, T: 1.0, s0: 2.0, a: 1.0, b: 1.5, delta: 4}}
  x: {b: 1.2, k: 0.36, g_m: 1.5}
formation: {levels: 22, per_level: 1, x_f: [1], jitter_m: 0.5, jitter_mps: 0.1}
expect:
  collisions: 0
  ring:
    jam_time_s: {min: 60, max: 290}
    wave_speed_kmh: {min: -30, max: -8}
    min_speed_mps: {max: 0.5}
    min_arc_gap_m: {min: 0.5}
  quick: {duration_s: 20, collisions: 0, ring: {min_speed_mps: {min: 2.5}}}
