"""Analysis of recorded runs: bag loading, metrics, report with figures.

Modules
-------
rundata    load_run(bag) -> core.run.RunData (mcap + mcap_ros2); the metrics are
           core.metrics.compute_metrics(RunData) (the ``--json`` schema)
paper      the paper's Table 3 rows
plots      PNG figures like the paper's Figs. 5-16
report     write_report(runs, out_dir): report.md + metrics.json + figures

A RunData goes back to a bag through the one offline bag writer,
``aftdo_ros.recording.offline.write_bag`` (fed by ``RunData.records()``).
The analysis itself works without rclpy. The orchestration of comparisons (it runs the
launcher or the offline simulator, then this analysis) is ``aftdo_ros.comparison``,
beside the launcher.
"""
