# fault_injector_node parameters (--ros-args --params-file).
/**:
  ros__parameters:
    input_timeout_s: 2.0
    stale_periods: 10
