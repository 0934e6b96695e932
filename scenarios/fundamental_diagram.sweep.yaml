name: fundamental_diagram
description: |
  The free branch of each law's fundamental diagram on open_road's road (16 m,
  three slots 4 m apart, g_y/W = 20 m, 15 m/s): Poisson demand from 800 to
  12,000 veh/h (10 % to 150 % of the paper's law's capacity m W v_free / g_y =
  8,100 veh/h; IDM's homogeneous capacity with Treiber's parameters, whose
  v0 = 33.3 m/s, is 5,297 veh/h for 4.5 m cars, docs/open-roads.md), for the
  consensus law and IDM. Measured per run: the section's flow, density and space-mean speed
  (Edie, 200-500 m), the loop's flow at 400 m, and whether the entry queue
  grows (backlog.grows: waiting at the end above waiting at half time plus two
  Poisson sigmas of the second half's arrivals). A law's measured capacity is
  the largest demand whose backlog does not grow (4,500 and 5,000 veh/h place
  IDM's). 22 runs of 240 s, about 1 minute on 2 workers.
  `laneless sweep-plot recordings/sweeps/fundamental_diagram` draws q(k) and
  u(k) per law with each law's measured capacity.
scenario: open_road.yaml
set:
  time.duration_s: 240
  time.record_every: 100
grid:
  laws.y.model: [consensus, idm]
  demand.0.rate_veh_per_h: [800, 1600, 2700, 4000, 4500, 5000, 5400, 6800, 8100, 10000, 12000]
measure:
  - detectors.mid.flow_veh_per_h
  - detectors.mid.density_veh_per_km
  - detectors.mid.mean_speed_mps
  - detectors.loop_400.flow_veh_per_h
  - backlog.grows
  - backlog.waiting_at_end
  - backlog.waiting_at_half_time
results:
  dir: recordings/sweeps/fundamental_diagram
  format: csv
  record: false
