# estimator_node parameters (--ros-args --params-file).
/**:
  ros__parameters:
    input_timeout_s: 2.0     # lockstep: wall s to wait for the previous tick's motor command
    stale_periods: 10
    truth_fallback_s: 0.1    # realtime: wall s without sensors/odom, then run on sim/odom (0 = never)
