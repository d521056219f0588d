# Scenario B of the paper (its main case, Table 3): hover at 5 m in a constant
# wind; at t_f = 8.5 s motors 2 and 3 drop to 90 % SPEED (81 % thrust each)
# together with a sensor fault.
# Sensor fault (chosen here, the paper does not say which): a step bias of
# +0.05 rad/s (2.9 deg/s, a typical MEMS gyro bias shift) on the roll-rate
# gyro p. The attitude is measured separately (from the quaternion), so this
# is a rate-sensor bias: it shifts the roll equilibrium by about b / delta_eff
# (~1 mrad) and the observers see it as a velocity step at t_f.
# Measured results: see the engineer's report / `aftdo sim paper_b --json`.
name: paper_b
description: "Scenario B: motors 2 and 3 at 90 % speed + roll-gyro bias at 8.5 s, hover 5 m, constant wind"
preset: realistic
duration: 20.0
seed: 1
rates: {plant_dt: 0.001, control_hz: 250.0, position_hz: 50.0}
reference: {kind: hover, position: [0.0, 0.0, 5.0], yaw: 0.0}
wind:
  - {kind: constant, velocity: [2.0, 1.0, 0.0]}   # m/s world (Assumption 1)
faults:
  - {kind: loe, motor: 2, efficiency: 0.9, start: 8.5}
  - {kind: loe, motor: 3, efficiency: 0.9, start: 8.5}
  - {kind: sensor_bias, channel: p, value: 0.05, start: 8.5}
limits: {tilt_max_deg: 35.0, saturation_limit_s: 2.0}
