# recorder_node parameters as started by `aftdo run` (output is given with -p); every
# value is the node's declared default (test/test_param_defaults.py).
/**:
  ros__parameters:
    history_depth: 10000     # keep last, per topic (1000 lost messages at 15k msg/s when loaded)
    compression: zstd        # MCAP chunk compression: zstd, none or lz4
    discovery_period: 0.5
    flush_period: 1.0
