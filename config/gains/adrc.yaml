# Tuned gains of the adrc family (observer eso), preset realistic: written by aftdo tune
# (docs/tuning.md). Training cost 1.8531 (built-in defaults) -> 1.3839.
# Re-run: aftdo tune adrc --budget 200 --seed 0 --out <this file>
family: adrc
preset: realistic
observer: eso
gains:
  position: {w_c: 6.723, w_o: 26.36}
  attitude: {w_c: 26.36, w_o: 109.0}
observers:
  eso:
    w_o: [15.9, 15.9, 15.9, 23.43, 23.43, 23.43]
provenance:
  cost_default: 1.853103
  cost_tuned: 1.383913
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
  - name: position.w_c
    default: 4.802464031458831
    bounds: [1.201, 19.21]
  - name: position.w_o
    default: 19.209856125835323
    bounds: [4.802, 76.84]
  - name: attitude.w_c
    default: 16.45692899441491
    bounds: [4.114, 65.83]
  - name: attitude.w_o
    default: 65.82771597765964
    bounds: [16.46, 263.3]
  - name: eso.w_o.translation
    default: 12.05587204859436
    bounds: [3.014, 48.22]
  - name: eso.w_o.rotation
    default: 71.79765568161311
    bounds: [17.95, 287.2]
  bound_factor: 4.0
  digits: 4
  budget: 200
  evaluations: 142
  optimiser: {name: scipy.optimize.differential_evolution (best1bin) + pattern search x0.7/x1.3,
    seed: 0, population: 12, generations: 8, pop_per_param: 2, pattern_sweeps: 3, scipy: 1.18.1,
    workers: 1}
  package_version: 0.1.0
  git_commit: 57338c548e6688858c9804c9ece6d60b3208b61a+dirty
  python: 3.12.1
  date: '2026-12-21T08:15:41+00:00'
  wall_time_s: 781.5
