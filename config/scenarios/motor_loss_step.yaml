# A complete motor loss during a 2 m step: hover at 5 m in the constant wind
# of the paper scenarios, the reference steps 2 m along x at 8 s (the shaper
# flies it as a trapezoid, docs/controllers.md#reference-shaper), motor 1
# fails completely at 8.8 s, at about the full speed of the move. Other rotors:
# `bench/motion_loss_table.py` (a per-motor override of `faults[0].motor`);
# docs/motor_loss.md#in-motion.
name: motor_loss_step
description: "2 m step along x at 8 s, constant wind, benchmark mismatch; motor 1 fails at 8.8 s"
preset: realistic
duration: 20.0
seed: 1
rates: {plant_dt: 0.001, control_hz: 250.0, position_hz: 50.0}
reference: {kind: step, position: [0.0, 0.0, 5.0], target: [2.0, 0.0, 5.0], start: 8.0,
            yaw: 0.0}
wind:
  - {kind: constant, velocity: [2.0, 1.0, 0.0]}   # m/s world
faults:
  - {kind: motor_failure, motor: 1, start: 8.8}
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
