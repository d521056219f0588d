# Training case of `aftdo tune` (docs/tuning.md): one rotor loses effectiveness.
# Motor 1 at 85 % speed (72 % thrust) at 3.3 s, another wind than paper_b's.
name: train_loe_one
description: "Tuning: motor 1 at 85 % speed at 3.3 s, hover 5 m, constant wind (not a benchmark case)"
preset: realistic
duration: 8.0
seed: 102
rates: {plant_dt: 0.001, control_hz: 250.0, position_hz: 50.0}
reference: {kind: hover, position: [0.0, 0.0, 5.0], yaw: 0.0}
limits: {tilt_max_deg: 35.0, saturation_limit_s: 2.0}
# Benchmark noise and model mismatch of paper_b (docs/faults.md#sensor-noise).
noise: {position: 0.005, velocity: 0.010, attitude: 0.002, body_rate: 0.003}
model: {mass: 1.10, inertia: 0.85, k_f: 0.95, motor_time_constant: 1.5}
estimator: shared
wind:
  - {kind: constant, velocity: [-1.5, 1.0, 0.0]}
faults:
  - {kind: loe, motor: 1, efficiency: 0.85, start: 3.3}
