# position_node parameters (--ros-args --params-file).
/**:
  ros__parameters:
    input_timeout_s: 2.0     # lockstep: wall s to wait for a required input (setpoints)
    optional_timeout_s: 1.0  # lockstep: wall s to wait for observer/disturbance, then none
    stale_periods: 10        # realtime: d_hat older than this many control periods is stale
    truth_fallback_s: 0.1    # realtime: wall s without sensors/odom, then run on sim/odom (0 = never)
