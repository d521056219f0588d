# Training case of `aftdo tune` (docs/tuning.md): a 1-cosine wind gust at 3.0 s
# (the explicit fault time of the metrics) and a yaw-rate gyro bias at 5.0 s.
name: train_gust
description: "Tuning: 1-cosine gust at 3 s + r gyro bias at 5.0 s, hover 5 m (not a benchmark case)"
preset: realistic
duration: 8.0
seed: 104
fault_time: 3.0
rates: {plant_dt: 0.001, control_hz: 250.0, position_hz: 50.0}
reference: {kind: hover, position: [0.0, 0.0, 5.0], yaw: 0.0}
limits: {tilt_max_deg: 35.0, saturation_limit_s: 2.0}
# Benchmark noise and model mismatch of paper_b (docs/faults.md#sensor-noise).
noise: {position: 0.005, velocity: 0.010, attitude: 0.002, body_rate: 0.003}
model: {mass: 1.10, inertia: 0.85, k_f: 0.95, motor_time_constant: 1.5}
estimator: shared
wind:
  - {kind: constant, velocity: [0.5, 0.5, 0.0]}
  - {kind: gust, amplitude: [2.5, -1.5, 0.5], duration: 1.5, start: 3.0}
faults:
  - {kind: sensor_bias, channel: r, value: 0.03, start: 5.0}
