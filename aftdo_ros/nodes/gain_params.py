"""Controller gains of a running node as ROS parameters (``ros2 param set``, rqt_reconfigure).

position_node and attitude_node declare ``gains.<key>`` for the gains their
family's law uses (:data:`FAMILY_KEYS`), each a double with a range
(:data:`RANGES`), started at the value the scenario and preset give
(``core.controllers.laws.gain_array``). A change is checked (range by rcl,
then the whole loop rebuilt with ``gain_array``: a refused combination
changes nothing and says why) and applied after the set succeeded by
replacing the controller's gain array in place, so the next tick computes
with it. Overrides at start (``-p gains.k:=9``, a params file) apply from
tick 0. A gain the scenario gives per channel (three different values) is
not declared.
"""
from typing import Dict

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rcl_interfaces.msg import SetParametersResult

from aftdo_ros.core.controllers.laws import FAMILY_KEYS as LAW_KEYS, G, gain_array
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.pipeline import family_gains

#: the gains each family's law reads that are columns of its gain array
#: (core/controllers/laws.py: FAMILY_KEYS; smc_robust's eta_robust is a default only)
FAMILY_KEYS = {fam: tuple(k for k in keys if k in G) for fam, keys in LAW_KEYS.items()}
#: allowed range of each gain (rcl refuses a value outside it); the default range holds
#: every value the tuner may ship (PID's attitude ki: w_c^3 ~ 4.5e3, searched up to 4x)
RANGES = {'a': (0.01, 0.99), 'eps': (1e-4, 100.0), 'phi': (1e-4, 100.0)}
DEFAULT_RANGE = (0.0, 1e6)
PREFIX = 'gains.'


class GainParameters:
    """The ``gains.*`` parameters of one loop's controller (``ctrl.gains``, (3, NG))."""

    def __init__(self, node, ctrl, loop: str) -> None:
        self.node = node
        self.ctrl = ctrl
        self.loop = loop
        self.family = node.controller
        self.preset = getattr(node.scenario.nominal_params, 'name', None)
        self.base = family_gains(node.scenario, self.family, loop)
        self.values: Dict[str, float] = {}
        for key in FAMILY_KEYS.get(self.family, ()):
            col = np.asarray(ctrl.gains[:, G[key]], dtype=float)
            if not np.all(col == col[0]):
                continue      # per-channel values from the scenario: not one parameter
            lo, hi = RANGES.get(key, DEFAULT_RANGE)
            value = float(min(max(col[0], lo), hi))
            node.declare_parameter(PREFIX + key, value, ParameterDescriptor(
                type=ParameterType.PARAMETER_DOUBLE,
                description=f'{loop} loop gain {key} of the {self.family} law (all three '
                            'channels), applied from the next tick',
                floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)]))
            # an override (-p gains.k:=9, a params file) is the value from the first tick
            self.values[key] = float(node.get_parameter(PREFIX + key).value)
        if any(self.values[k] != float(ctrl.gains[0, G[k]]) for k in self.values):
            try:
                ctrl.gains[:] = self._build(self.values)
            except ConfigError as exc:
                raise ConfigError(f'parameters {PREFIX}*: {exc}') from None
            ctrl.reset()
        self.applied = 0
        node.add_on_set_parameters_callback(self._check)
        node.add_post_set_parameters_callback(self._apply)

    def _build(self, values: Dict[str, float]) -> np.ndarray:
        return gain_array(self.loop, self.family, {**self.base, **values},
                          where=f'{PREFIX}{self.loop}', preset=self.preset)

    def _mine(self, params) -> Dict[str, float]:
        return {p.name[len(PREFIX):]: float(p.value) for p in params
                if p.name.startswith(PREFIX) and p.name[len(PREFIX):] in self.values}

    def _check(self, params) -> SetParametersResult:
        new = self._mine(params)
        if new:
            try:
                self._build({**self.values, **new})
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply(self, params) -> None:
        new = self._mine(params)
        if not new:
            return
        self.values.update(new)
        self.ctrl.gains[:] = self._build(self.values)
        self.applied += 1
        self.node.get_logger().info(
            f'{self.loop} gains set ({", ".join(f"{k}={v:g}" for k, v in sorted(new.items()))})'
            ': applied from the next tick')
