"""aftdo_ros: adaptive finite-time fault-tolerant quadrotor control on ROS 2 Jazzy.

Layout
------
core/        numpy/scipy only: plant, faults, observers, controllers, scenarios,
             the offline closed-loop simulator (never imports rclpy)
nodes/       thin rclpy adapters, one node per module
recording/   rosbag2-compatible MCAP writing, reading and recovery
analysis/    metrics, bag loading, report and figures
commands/    the ``aftdo`` command-line subcommands
bench/       benchmarks behind ``aftdo bench``
"""

__version__ = '0.1.0'
