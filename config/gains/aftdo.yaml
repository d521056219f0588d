# Tuned gains of the aftdo family (observer aftdo), preset realistic: written by aftdo tune
# (docs/tuning.md). Training cost 1.6899 (built-in defaults) -> 1.5394.
# Re-run: aftdo tune aftdo --budget 200 --seed 0 --out <this file>
family: aftdo
preset: realistic
observer: aftdo
gains:
  position: {delta: 1.278, k: 4.611, sigma: 0.9167}
  attitude: {delta: 16.49, k: 10.54, sigma: 1.762}
observers:
  aftdo:
    L_min: [9.353, 9.353, 9.353, 8.624, 8.624, 8.624]
    L0: [9.353, 9.353, 9.353, 8.624, 8.624, 8.624]
provenance:
  cost_default: 1.689876
  cost_tuned: 1.539362
  training:
    scenarios: [train_hover, train_loe_one, train_loe_two, train_gust]
    seeds: [101, 102]
    duration_s: null
    noise_scale: 1.0
    model: scenario
    estimator: shared
  cost:
    definition: docs/tuning.md#cost
    weights: {E_RMS: 0.02, E_RESPONSE: 0.01, U_REF: 100.0, U_MAX: 40.0, P_VAR: 5.0, SAT_REF: 0.2,
      P_SAT: 5.0, P_LOST: 100.0}
  parameters:
  - name: position.delta
    default: 1.0
    bounds: [0.25, 4.0]
  - name: position.k
    default: 5.0
    bounds: [1.25, 20.0]
  - name: position.sigma
    default: 1.0
    bounds: [0.25, 4.0]
  - name: attitude.delta
    default: 5.0
    bounds: [1.25, 20.0]
  - name: attitude.k
    default: 20.0
    bounds: [5.0, 80.0]
  - name: attitude.sigma
    default: 2.0
    bounds: [0.5, 8.0]
  - name: aftdo.L_min.translation
    default: 2.7000000000000006
    bounds: [0.675, 10.8]
  - name: aftdo.L_min.rotation
    default: 30.0
    bounds: [7.5, 120.0]
  bound_factor: 4.0
  digits: 4
  budget: 200
  evaluations: 166
  optimiser: {name: scipy.optimize.differential_evolution (best1bin) + pattern search x0.7/x1.3,
    seed: 0, population: 16, generations: 6, pop_per_param: 2, pattern_sweeps: 4, scipy: 1.18.1,
    workers: 1}
  package_version: 0.1.0
  git_commit: 65c8b90f41d8fcf145c202bb609ca5f90ae523fd
  python: 3.12.1
  date: '2026-12-21T08:37:21+00:00'
  wall_time_s: 2095.3
