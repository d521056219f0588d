# sim_node parameters (--ros-args --params-file). Structural parameters
# (scenario, mode, controller, observer, seed, duration) are given by the
# launcher with -p; these are the tunables. Doubles are written 1.0, not 1.
/**:
  ros__parameters:
    hold_s: 0.5              # sim s the plant holds the last motor command, then cuts motors
    bypass_s: 0.1            # realtime: faulted command this much older than the nominal: apply the nominal (0 = never)
    wait_for_graph_s: 60.0   # wall s to wait for the other nodes before exiting with code 3
    start_delay_s: 0.0       # wall s after the readiness handshake before tick 0
    input_timeout_s: 2.0     # lockstep: wall s to wait for a tick's commands, then hold
    stale_periods: 10        # realtime: control periods before an input counts as stale
