# Tuned gains of the smc_robust family (observer none), preset realistic: written by aftdo tune
# (docs/tuning.md). Training cost 5.8850 (built-in defaults) -> 3.7046.
# Re-run: aftdo tune smc_robust --budget 200 --seed 0 --out <this file>
family: smc_robust
preset: realistic
observer: none
gains:
  position: {delta: 2.592, k: 2.683, sigma: 1.57, eta_robust: 0.8052}
  attitude: {delta: 16.68, k: 9.906, sigma: 0.6341, eta_robust: 4.441}
observers: {}
provenance:
  cost_default: 5.884982
  cost_tuned: 3.704613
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
  - name: position.eta_robust
    default: 1.5
    bounds: [0.375, 6.0]
  - name: attitude.delta
    default: 5.0
    bounds: [1.25, 20.0]
  - name: attitude.k
    default: 20.0
    bounds: [5.0, 80.0]
  - name: attitude.sigma
    default: 2.0
    bounds: [0.5, 8.0]
  - name: attitude.eta_robust
    default: 15.0
    bounds: [3.75, 60.0]
  bound_factor: 4.0
  digits: 4
  budget: 200
  evaluations: 184
  optimiser: {name: scipy.optimize.differential_evolution (best1bin) + pattern search x0.7/x1.3,
    seed: 0, population: 16, generations: 6, pop_per_param: 2, pattern_sweeps: 5, scipy: 1.18.1,
    workers: 1}
  package_version: 0.1.0
  git_commit: 536f0670f183bbb99530b6c9e7fd1c821ffe64ec
  python: 3.12.1
  date: '2026-12-21T08:30:05+00:00'
  wall_time_s: 968.5
