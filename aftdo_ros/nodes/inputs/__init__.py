"""Inputs a node owns: each subscribes its topics on the node and turns messages into values.

* :class:`~aftdo_ros.nodes.inputs.command.CommandInput`: ``control/motor_cmd``, the
  previous tick's command (estimator_node, observer_node).
* :class:`~aftdo_ros.nodes.inputs.dhat.DhatInput`: ``observer/disturbance``.
* :class:`~aftdo_ros.nodes.inputs.isolation_input.IsolationInput`: ``fault/isolation``.
* :class:`~aftdo_ros.nodes.inputs.measurement.MeasurementInput`: ``sensors/odom``,
  with the realtime truth fallback on ``sim/odom``.
* :class:`~aftdo_ros.nodes.inputs.setpoints_input.SetpointsInput`:
  ``control/attitude_setpoint`` and ``control/thrust_setpoint``.
* :class:`~aftdo_ros.nodes.inputs.goals.GoalInput`: ``control/goal`` and
  ``control/path`` (position goals from ROS), answered on ``control/goal_status``.

An input is built by the node's constructor, in the order its subscriptions
should be made, and uses only the node's public API (``subscribe``,
``event``, ``finite_or_reject``, ``lockstep``, ``pump``, ...).
"""
