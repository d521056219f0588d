# Tuned gains of the pid family (observer none), preset realistic: written by aftdo tune
# (docs/tuning.md). Training cost 2.9975 (built-in defaults) -> 1.4407.
# Re-run: aftdo tune pid --budget 200 --seed 0 --out <this file>
family: pid
preset: realistic
observer: none
gains:
  position: {kp: 69.19, kv: 9.529, ki: 357.2}
  attitude: {kp: 815.3, kv: 37.86, ki: 1245.0}
observers: {}
provenance:
  cost_default: 2.997547
  cost_tuned: 1.440701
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
  - name: position.kp
    default: 69.19098232036741
    bounds: [17.3, 276.8]
  - name: position.kv
    default: 14.407392094376492
    bounds: [3.602, 57.63]
  - name: position.ki
    default: 110.76240129828948
    bounds: [27.69, 443.0]
  - name: attitude.kp
    default: 812.4915357816423
    bounds: [203.1, 3250.0]
  - name: attitude.kv
    default: 49.37078698324473
    bounds: [12.34, 197.5]
  - name: attitude.ki
    default: 4457.038504307203
    bounds: [1114.0, 17830.0]
  bound_factor: 4.0
  digits: 4
  budget: 200
  evaluations: 153
  optimiser: {name: scipy.optimize.differential_evolution (best1bin) + pattern search x0.7/x1.3,
    seed: 0, population: 12, generations: 8, pop_per_param: 2, pattern_sweeps: 4, scipy: 1.18.1,
    workers: 1}
  package_version: 0.1.0
  git_commit: 269014c12957aadc072719b320701d99f489a3c2
  python: 3.12.1
  date: '2026-12-21T08:25:17+00:00'
  wall_time_s: 679.6
