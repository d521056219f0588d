# Preset reproducing the paper (Table 1): m = 2 kg, l = 0.2 m, Ix = Iy = 1.25,
# Iz = 2.5 kg m^2. Note: this inertia is physically impossible for 2 kg on
# 0.2 m arms (a 2 kg ring of radius 0.2 m has 0.04 kg m^2); use 'realistic'
# for anything but reproducing the paper. Every value the paper omits is
# chosen below and marked "(chosen)". SI units; keys in plant/params.py.
mass: 2.0                     # kg (Table 1)
gravity: 9.81                 # m/s^2 (chosen; the paper gives none)
arm_length: 0.2               # m (Table 1)
inertia: [1.25, 1.25, 2.5]    # kg m^2 (Table 1, "N s^2/rad")
k_f: 1.2e-5                   # N/(rad/s)^2 (chosen, same rotors as 'realistic')
k_m: 1.92e-7                  # N m/(rad/s)^2 (chosen: c = 0.016 m)
motor_time_constant: 0.02     # s (chosen; the paper's Simulink model has no lag)
omega_min: 0.0                # rad/s (chosen)
omega_max: 900.0              # rad/s (chosen: F_max = 9.72 N, 2x hover thrust)
rotor_inertia: 3.0e-5         # kg m^2 (chosen; the paper names I_r but gives no value)
# The paper's model, Eqs. (2)-(3), has no drag: K_t = K_r = 0 (chosen to match).
drag_translational: [0.0, 0.0, 0.0]   # N s/m
drag_rotational: [0.0, 0.0, 0.0]      # N m s
# The paper's wind is a constant disturbance (Assumption 1); it enters through
# F_w = K_w (v_wind - v) (chosen, same as 'realistic').
drag_wind: [0.25, 0.25, 0.35]         # N s/m
layout: plus                  # paper Fig. 1: motor 1 +x, 2 +y, 3 -x, 4 -y
spin: [1, -1, 1, -1]          # motors 1, 3 CCW; 2, 4 CW (paper: Omega_r = O1 - O2 + O3 - O4)
