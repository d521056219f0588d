# Training case of `aftdo tune` (docs/tuning.md): two adjacent rotors lose
# effectiveness together with a pitch-rate gyro bias (paper_b's kind of combined
# fault on other motors, at another time and magnitude).
name: train_loe_two
description: "Tuning: motors 3 and 4 at 88 % speed + q gyro bias at 3.7 s, hover 5 m, wind (not a benchmark case)"
preset: realistic
duration: 8.0
seed: 103
rates: {plant_dt: 0.001, control_hz: 250.0, position_hz: 50.0}
reference: {kind: hover, position: [0.0, 0.0, 5.0], yaw: 0.0}
limits: {tilt_max_deg: 35.0, saturation_limit_s: 2.0}
# Benchmark noise and model mismatch of paper_b (docs/faults.md#sensor-noise).
noise: {position: 0.005, velocity: 0.010, attitude: 0.002, body_rate: 0.003}
model: {mass: 1.10, inertia: 0.85, k_f: 0.95, motor_time_constant: 1.5}
estimator: shared
wind:
  - {kind: constant, velocity: [1.5, 1.5, 0.0]}
faults:
  - {kind: loe, motor: 3, efficiency: 0.88, start: 3.7}
  - {kind: loe, motor: 4, efficiency: 0.88, start: 3.7}
  - {kind: sensor_bias, channel: q, value: -0.04, start: 3.7}
