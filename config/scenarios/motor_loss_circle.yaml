# A complete motor loss while circling in gusts: circle_gusts (circle r = 2 m,
# T = 12 s at 5 m, Dryden turbulence, two 1-cosine gusts) with the benchmark's
# model mismatch; motor 1 fails completely at 10 s (after the first gust, at
# full circling speed). Other rotors: `bench/motion_loss_table.py` (a
# per-motor override of `faults[0].motor`); docs/motor_loss.md#in-motion.
name: motor_loss_circle
description: "Circle r = 2 m in gusts, benchmark mismatch; motor 1 fails completely at 10 s"
preset: realistic
duration: 24.0
seed: 1
rates: {plant_dt: 0.001, control_hz: 250.0, position_hz: 50.0}
reference: {kind: circle, center: [0.0, 0.0], radius: 2.0, period: 12.0, altitude: 5.0,
            yaw: 0.0, ramp: 3.0}
wind:
  - {kind: dryden, airspeed: 5.0, altitude: 5.0, w20: 3.0, mean: [1.5, 0.0, 0.0]}
  - {kind: gust, amplitude: [3.0, 0.0, 0.0], duration: 2.0, start: 6.0}
  - {kind: gust, amplitude: [0.0, -2.5, 0.5], duration: 1.5, start: 14.0}
faults:
  - {kind: motor_failure, motor: 1, start: 10.0}
limits: {tilt_max_deg: 35.0, saturation_limit_s: 2.0}
noise:
  position: 0.005     # m, world x y z
  velocity: 0.010     # m/s, world vx vy vz
  attitude: 0.002     # rad, small body-frame rotation of the measured attitude
  body_rate: 0.003    # rad/s, body p q r
model:
  mass: 1.10                  # +10 %
  inertia: 0.85               # -15 % (all three axes)
  k_f: 0.95                   # -5 % thrust coefficient
  motor_time_constant: 1.5    # x1.5
