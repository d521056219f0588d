"""aftdo_ros: adaptive finite-time fault-tolerant quadrotor control on ROS 2 Jazzy.

The package's layout (every package and its modules) is the map in
docs/internals.md#layout, which test_structure checks against the tree.
"""

__version__ = '0.1.0'
