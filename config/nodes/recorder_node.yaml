# recorder_node parameters as started by `aftdo run` (output is given with -p).
/**:
  ros__parameters:
    history_depth: 1000
    discovery_period: 0.5
    flush_period: 1.0
