# Single-motor loss of effectiveness (motor 1) at 8.5 s, hover at 5 m, no wind.
# `aftdo sim loe_sweep` runs the LOE listed under `faults` (70 % speed); a campaign
# with a `loe` axis (SPEED, thrust = efficiency^2) sweeps it
# (config/campaigns/loe_wind.yaml, docs/campaigns.md). With the
# realistic preset's thrust headroom r = 2.20 the largest LOE full attitude
# control recovers is about lambda_min = 1 / r = 0.45 in thrust, i.e.
# efficiency ~ 0.67 in speed (docs/faults.md#actuator-faults).
# Measured (aftdo, 14 s runs, omega_max 900 rad/s): efficiency 0.95..0.75
# recover (max |z error| <= 0.016 m, overshoot 0.03..0.31 %). With 948 rad/s
# (12 s runs): AFTDO-FTC isolates motor 1 at 0.7, 0.6 and 0.5 (thrust below 0.5)
# and flies the reduced-attitude mode, no loss of control (max |z error| 0.06,
# 0.11, 0.15 m); ADRC (no mode) loses control at 0.6.
name: loe_sweep
description: "Single-motor LOE sweep on motor 1 at 8.5 s, hover 5 m"
preset: realistic
duration: 16.0
seed: 1
rates: {plant_dt: 0.001, control_hz: 250.0, position_hz: 50.0}
reference: {kind: hover, position: [0.0, 0.0, 5.0], yaw: 0.0}
faults:
  - {kind: loe, motor: 1, efficiency: 0.7, start: 8.5}
# Sensor noise (benchmark, docs/faults.md#sensor-noise; not a fault, never the fault
# time): seeded white Gaussian, 1 sigma, on the measured outputs, the output of
# a good onboard estimator; `--noise-scale K` scales all of them (0 = off).
noise:
  position: 0.005     # m, world x y z
  velocity: 0.010     # m/s, world vx vy vz
  attitude: 0.002     # rad, small body-frame rotation of the measured attitude
  body_rate: 0.003    # rad/s, body p q r
# Nominal model: exact (no `model:` section); the paper scenarios carry a mismatch.
