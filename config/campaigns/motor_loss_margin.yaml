# Survival boundary of a complete motor loss (docs/motor_loss.md#margin): scenario A
# (hover at 5 m, a motor lost at 8.5 s with the roll-gyro bias, the benchmark's noise
# and model mismatch), AFTDO-FTC with the shared estimator; the top rotor speed
# omega_max (thrust margin 4 F_max / (m g) = 2.20 (948 / 639)^2 / 2.20 ...: 1.98 at
# 900 rad/s, 2.07 at 920, 2.20 at 948, 2.45 at 1000) x the lost motor x the constant
# wind speed (toward the base wind's heading). 7 x 4 x 2 grid x 3 samples (each its own
# scenario seed, drawn from the campaign seed) = 168 runs of 13.5 s. `aftdo campaign motor_loss_margin --out DIR`, then
# `python bench/motor_loss_margin_figure.py DIR` for the figure.
name: motor_loss_margin
description: "Complete motor loss: omega_max x lost motor x wind, AFTDO-FTC, shared estimator"
scenario: paper_a
estimator: shared
seed: 0
seeds: 3
controllers: [aftdo]
axes:
  omega_max: [900, 920, 930, 940, 948, 980, 1020]
  motor: [1, 2, 3, 4]
  wind_speed: [0.0, 2.236]
  post_fault: 5.0
report: {heatmap: [omega_max, motor], worst: 3, bins: 4}
bags: {worst: 0}
