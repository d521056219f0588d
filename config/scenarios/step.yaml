# A 3.6 m horizontal step with no fault: hover at 5 m, the reference jumps to
# (3, 2, 5) m at 5 s; the constant wind and the benchmark's noise and model
# mismatch of the paper scenarios. The reference shaper (docs/controllers.md#reference-shaper)
# turns the jump into a speed- and acceleration-limited trapezoid for every family.
name: step
description: "3.6 m horizontal step at 5 s, hover 5 m, constant wind, no fault"
preset: realistic
duration: 15.0
seed: 1
rates: {plant_dt: 0.001, control_hz: 250.0, position_hz: 50.0}
reference: {kind: step, position: [0.0, 0.0, 5.0], target: [3.0, 2.0, 5.0], start: 5.0,
            yaw: 0.0}
wind:
  - {kind: constant, velocity: [2.0, 1.0, 0.0]}   # m/s world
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
