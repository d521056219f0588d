# Tuned gains of the smc family (observer none), preset realistic: written by aftdo tune
# (docs/tuning.md). Training cost 8.5149 (built-in defaults) -> 3.8063.
# Re-run: aftdo tune smc --budget 200 --seed 0 --out <this file>
family: smc
preset: realistic
observer: none
gains:
  position: {delta: 0.2818, k: 8.656, sigma: 1.643}
  attitude: {delta: 16.02, k: 14.69, sigma: 0.5699}
observers: {}
provenance:
  cost_default: 8.514899
  cost_tuned: 3.806275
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
  bound_factor: 4.0
  digits: 4
  budget: 200
  evaluations: 148
  optimiser: {name: scipy.optimize.differential_evolution (best1bin) + pattern search x0.7/x1.3,
    seed: 0, population: 12, generations: 8, pop_per_param: 2, pattern_sweeps: 4, scipy: 1.18.1,
    workers: 1}
  package_version: 0.1.0
  git_commit: 269014c12957aadc072719b320701d99f489a3c2
  python: 3.12.1
  date: '2026-12-21T08:27:26+00:00'
  wall_time_s: 799.2
