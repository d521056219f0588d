"""Analysis of recorded runs: bag loading, metrics tables, report with figures.

Its modules are in the map of docs/internals.md#layout. A RunData goes back
to a bag through the one offline bag writer, ``aftdo_ros.recording.offline.write_bag``
(fed by ``RunData.records()``). The analysis itself works without rclpy; the
orchestration of comparisons (it runs the launcher or the offline simulator,
then this analysis) is ``aftdo_ros.comparison``, beside the launcher.
"""
