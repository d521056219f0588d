"""The one home of the number checks every input parser uses.

A *real* is an ``int``, ``float`` or numpy scalar of either kind, and never a
``bool`` (YAML's ``true`` is not 1.0); an *integer* is an ``int`` or numpy
integer, never a ``bool``. The predicates answer; the two raising helpers
turn a failed check into a :class:`~aftdo_ros.core.errors.ConfigError` whose
message names the field (``what``). Pure Python (``numbers`` covers the numpy
scalars), so the launcher and the CLI use it without importing numpy.
"""

import math
import numbers
from typing import Any, Optional

from aftdo_ros.core.errors import ConfigError


def is_real(v: Any) -> bool:
    """True for an int, float or numpy number that is not a bool (may be inf/nan)."""
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def is_finite_real(v: Any) -> bool:
    """True for a real (see :func:`is_real`) that is finite."""
    return is_real(v) and math.isfinite(float(v))


def is_int(v: Any) -> bool:
    """True for an int or numpy integer that is not a bool."""
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def finite_real(v: Any, what: str, minimum: Optional[float] = None,
                strict: bool = False) -> float:
    """``v`` as a float, or a ConfigError naming ``what``.

    Parameters
    ----------
    v : Any
        The value to check.
    what : str
        The field name the message starts with (``'rates.plant_dt'``).
    minimum : float, optional
        Lower bound; ``v`` must be ``>= minimum`` (``> minimum`` if ``strict``).
    strict : bool
        Whether the bound is exclusive.
    """
    if not is_finite_real(v):
        raise ConfigError(f'{what}: must be a number, got {v!r}')
    if minimum is not None and (v < minimum or (strict and v <= minimum)):
        raise ConfigError(f'{what}: must be {">" if strict else ">="} {minimum:g}, got {v!r}')
    return float(v)


def integer(v: Any, what: str, lo: int = 0, hi: Optional[int] = None) -> int:
    """``v`` as an int in ``[lo, hi]`` (``hi`` None: no upper bound), or a ConfigError."""
    if not is_int(v) or v < lo or (hi is not None and v > hi):
        rng = f'>= {lo}' if hi is None else f'in {lo}..{hi}'
        raise ConfigError(f'{what}: must be an integer {rng}, got {v!r}')
    return int(v)
