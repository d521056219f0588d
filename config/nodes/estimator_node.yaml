# estimator_node parameters (--ros-args --params-file).
/**:
  ros__parameters:
    input_timeout_s: 2.0     # lockstep: wall s to wait for the previous tick's motor command
    stale_periods: 10
