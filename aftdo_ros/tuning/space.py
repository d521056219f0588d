"""What ``aftdo tune`` may change: each family's tunable parameters and their bounds.

Every family is tuned on a few physical parameters of its own law, per loop
(position, attitude; one value for the three channels of the loop), plus the
bandwidth of its observer when the law uses a disturbance estimate
(docs/tuning.md#tunable-parameters):

==========  ===================================================  ===================
family      law, per loop                                        observer
==========  ===================================================  ===================
aftdo       ``delta`` ``k`` ``sigma`` (surface, reaching, power)  AFTDO ``L_min`` x2
smc         ``delta`` ``k`` ``sigma``                            none
smc_robust  ``delta`` ``k`` ``sigma`` ``eta_robust``             none
adrc        ``w_c`` (double pole), ``w_o`` (its ESO states)      ESO ``w_o`` x2
pid         ``kp`` ``kv`` ``ki``                                 none
==========  ===================================================  ===================

An observer parameter is tuned per channel group (translation x y z, rotation
roll pitch yaw); the AFTDO's initial gain ``L0`` follows ``L_min``. A key the
gain array does not have (``controllers.laws.GAIN_KEYS``, ``DEFAULT_GAINS``) is
not tuned. Each
parameter ``p`` is searched in log space, ``p = p0 exp(x)`` with ``x`` in
``[-ln BOUND_FACTOR, ln BOUND_FACTOR]`` around its built-in default ``p0``
(``controllers.laws.gain_array`` of the preset, the observer's parameters of
``pipeline.observer_params`` without any gains file), so every family gets
the same relative search range. A value is rounded to :data:`DIGITS`
significant digits before it is flown, so the file holds exactly what was
scored.
"""
from dataclasses import dataclass
import math
from typing import Optional, Sequence

import numpy as np

from aftdo_ros.core import registry
from aftdo_ros.core.controllers.laws import DEFAULT_GAINS, G, gain_array
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.observers import make_observer
from aftdo_ros.core.pipeline import observer_params

#: Per family, per loop: the gains of its law that are tuned.
LAW_KEYS = {
    'aftdo': ('delta', 'k', 'sigma'),
    'smc': ('delta', 'k', 'sigma'),
    'smc_robust': ('delta', 'k', 'sigma', 'eta_robust'),
    'adrc': ('w_c', 'w_o'),
    'pid': ('kp', 'kv', 'ki'),
}
#: Families whose law uses the disturbance estimate (their observer is tuned too).
USES_ESTIMATE = ('aftdo', 'adrc')
#: Per observer: the parameter tuned per channel group, and the keys set equal to it.
OBSERVER_KEYS = {'aftdo': ('L_min', ('L0',)), 'eso': ('w_o', ()), 'ndo': ('l', ())}
#: Channel groups of an observer parameter: (name, first channel, end).
GROUPS = (('translation', 0, 3), ('rotation', 3, 6))
LOOPS = ('position', 'attitude')
#: Search range of every parameter: [p0 / BOUND_FACTOR, p0 BOUND_FACTOR].
BOUND_FACTOR = 4.0
#: Significant digits of a flown (and written) value.
DIGITS = 4
#: Parameters of a '(0, 2)' range (the NDO's l): the upper bound is clipped below it.
OPEN_UPPER = {'l': 1.9}


def rounded(value: float, digits: int = DIGITS) -> float:
    """``value`` rounded to ``digits`` significant digits."""
    if value == 0.0 or not math.isfinite(value):
        return float(value)
    return float(f'{value:.{digits - 1}e}')


@dataclass(frozen=True)
class Param:
    """One tunable parameter.

    Attributes
    ----------
    name : str
        ``'position.k'`` (a gain of a loop) or ``'aftdo.L_min.translation'`` (an
        observer parameter of a channel group).
    loop : str or None
        ``'position'`` / ``'attitude'`` for a gain, None for an observer parameter.
    observer : str or None
        The observer of an observer parameter.
    key : str
        The gain key (``controllers.laws``) or the observer's constructor keyword.
    group : tuple or None
        ``(first, end)`` channels of an observer parameter.
    default : float
        Built-in default ``p0`` (the centre of the search range).
    """

    name: str
    loop: Optional[str]
    observer: Optional[str]
    key: str
    group: Optional[tuple]
    default: float

    @property
    def bounds(self) -> tuple:
        """``(lo, hi)`` of ``x = ln(p / p0)``."""
        hi = math.log(BOUND_FACTOR)
        cap = OPEN_UPPER.get(self.key)
        if cap is not None:
            hi = min(hi, math.log(cap / self.default))
        return (-math.log(BOUND_FACTOR), hi)


class Space:
    """The tunable parameters of one family (and observer) on one scenario's preset.

    Parameters
    ----------
    family : str
        A controller family (``registry.CONTROLLERS``).
    observer : str
        The observer it flies with (``'none'``: no observer parameters).
    scenario : Scenario
        A training scenario loaded without gains files: its preset and its
        observer rules give the defaults.
    """

    def __init__(self, family: str, observer: str, scenario) -> None:
        self.family = registry.check_controller(family)
        self.observer = registry.check_observer(observer, family)
        self.preset = scenario.params.name
        params = []
        for loop in LOOPS:
            g = gain_array(loop, family, {}, preset=self.preset)
            for key in LAW_KEYS[family]:
                if key not in G and key not in DEFAULT_GAINS[loop]:
                    continue
                col = G.get(key)
                value = (float(np.mean(g[:, col])) if col is not None
                         else _law_default(loop, family, key, self.preset))
                params.append(Param(f'{loop}.{key}', loop, None, key, None, value))
        self.observer_defaults = {}
        if family in USES_ESTIMATE and self.observer != 'none':
            key, _ = OBSERVER_KEYS[self.observer]
            kw = observer_params(scenario, self.observer)
            obs = make_observer(self.observer, kw)
            vec = np.asarray(getattr(obs, key), dtype=float)
            self.observer_defaults = {k: np.asarray(v).tolist() for k, v in kw.items()}
            for gname, a, b in GROUPS:
                params.append(Param(f'{self.observer}.{key}.{gname}', None, self.observer,
                                    key, (a, b), float(np.mean(vec[a:b]))))
        self.params = tuple(params)

    @property
    def names(self) -> list:
        """The parameter names, in the order of the vector ``x``."""
        return [p.name for p in self.params]

    @property
    def bounds(self) -> list:
        """Bounds of ``x`` per parameter (log space)."""
        return [p.bounds for p in self.params]

    def values(self, x: Sequence[float]) -> np.ndarray:
        """Parameter values (rounded, :func:`rounded`) of the log-space vector ``x``."""
        x = np.asarray(x, dtype=float)
        if x.shape != (len(self.params),):
            raise ConfigError(f'tune: need {len(self.params)} parameters, got {x.shape}')
        return np.array([rounded(p.default * math.exp(v)) for p, v in zip(self.params, x)])

    def x_of(self, values: Sequence[float]) -> np.ndarray:
        """The log-space vector of parameter ``values`` (the inverse of :meth:`values`)."""
        return np.array([math.log(float(v) / p.default) for p, v in zip(self.params, values)])

    def sections(self, values: Sequence[float]) -> tuple:
        """``(gains, observers)``: the scenario sections of parameter ``values``:
        ``{loop: {key: value}}`` of the family and ``{observer: {key: [6 values]}}``."""
        gains = {loop: {} for loop in LOOPS}
        vecs = {}
        for p, v in zip(self.params, values):
            if p.loop is not None:
                gains[p.loop][p.key] = float(v)
            else:
                vec = vecs.setdefault(p.key, [0.0] * 6)
                vec[p.group[0]:p.group[1]] = [float(v)] * (p.group[1] - p.group[0])
        observers = {}
        if vecs:
            _, ties = OBSERVER_KEYS[self.observer]
            kw = {}
            for key, vec in vecs.items():
                kw[key] = vec
                for tied in ties:
                    kw[tied] = list(vec)
            observers[self.observer] = kw
        return gains, observers

    def from_sections(self, gains: dict, observers: dict) -> np.ndarray:
        """Parameter values read from a gains file's ``gains`` and ``observers``
        (a parameter the file does not give: its default)."""
        out = []
        for p in self.params:
            if p.loop is not None:
                v = (gains.get(p.loop) or {}).get(p.key, p.default)
            else:
                vec = (observers.get(p.observer) or {}).get(p.key)
                v = (p.default if vec is None
                     else float(np.mean(np.broadcast_to(np.asarray(vec, float), 6)
                                        [p.group[0]:p.group[1]])))
            out.append(float(np.mean(v)))
        return np.array(out)

    def describe(self) -> list:
        """JSON-able list of the parameters: name, default, bounds (values)."""
        return [{'name': p.name, 'default': p.default,
                 'bounds': [rounded(p.default * math.exp(b)) for b in p.bounds]}
                for p in self.params]


def _law_default(loop: str, family: str, key: str, preset: str) -> float:
    """Default of a gain that is not a column of the gain array (``eta_robust``)."""
    g = gain_array(loop, 'smc_robust', {}, preset=preset)
    if key == 'eta_robust':
        return float(np.mean(g[:, G['eta']]))
    raise ConfigError(f'tune: no default for {loop}.{key}')
