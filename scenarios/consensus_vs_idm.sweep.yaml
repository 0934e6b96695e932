name: consensus_vs_idm
description: |
  The paper's consensus law (eq. (2)) against the Intelligent Driver Model
  (Treiber, Hennecke and Helbing 2000, its Table 1 parameters) on the
  longitudinal axis of two formations: the paper's steady formation
  (scenarios/paper_steady.yaml, 4 x 3 cars 50 m apart at 1 m/s, its full
  5000 s) and the dense convoy (scenarios/quick_convoy.yaml, 3 x 3 cars 20 m
  apart at 10 m/s, 60 s), both started off equilibrium; the lateral law stays
  the paper's eq. (4). Four variants, each base at its own duration: about
  30 s on 2 cores (each paper_steady run ~10-15 s, each convoy run ~2 s).
  Measured per law, each against the law's own equilibrium: the level spacing
  error at the end (law.spacing_error_m: for consensus Theorem 3.1's gap
  g_y/W, equal to the paper's theory.max_level_gap_error_m; for IDM its
  equilibrium spacing s_e + car length, 8.1 m at 1 m/s and 22.6 m at 10 m/s),
  the speed error at the end, the contacts begun and the closest body gap
  over the run. theory.max_level_gap_error_m is kept as well: against g_y/W
  for both laws, it shows how far IDM ends from the paper's spacing.
  `laneless analyze quick_convoy --set laws.y.model=idm` says beforehand that
  IDM with these parameters is string unstable at 10 m/s. Side by side:
  `laneless sweep-plot recordings/sweeps/consensus_vs_idm --compare laws.y.model`
  (bars per base and law, and the table).
scenario: [paper_steady, quick_convoy]
grid:
  laws.y.model: [consensus, idm]
measure:
  - law.spacing_error_m
  - law.speed_error_mps
  - contacts.begun.total
  - contacts.min_gap_m
  - theory.max_level_gap_error_m
results:
  dir: recordings/sweeps/consensus_vs_idm
  format: csv
  record: false
