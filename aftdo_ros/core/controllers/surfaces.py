"""Singularity-free terminal sliding surface and the boundary-layer reaching law.

docs/controllers.md#sliding-surface. For the tracking error ``e`` (and ``e'``)::

    s       = e' + delta e + sigma beta(e)
    beta(e) = sig(e)^a                      for |e| >= eps
            = r1 e + r2 sig(e)^2            for |e| <  eps
    r1 = (2 - a) eps^(a-1),  r2 = (a - 1) eps^(a-2)

so that ``beta`` and ``beta'`` are continuous at ``|e| = eps`` (C1) and
``beta'`` is bounded at ``e = 0`` (the paper's ``e^(a-1)`` term is singular
there). ``0 < a < 1``. The reaching law is ``s' = -k s - eta sat(s / phi)``
with boundary layer ``phi`` (same units as ``s``).

In the linear region (``|e| < eps`` and ``|s| < phi``) the closed loop is
``e'' + (k + delta_eff + eta/phi) e' + k' delta_eff e = 0`` with
``delta_eff = delta + sigma r1`` and ``k' = k + eta/phi``: the poles are
``-k'`` and ``-delta_eff``.
"""
from numba import njit


@njit(cache=True, inline='always')
def sat(x):
    """Saturation ``clip(x, -1, 1)``."""
    if x > 1.0:
        return 1.0
    if x < -1.0:
        return -1.0
    return x


@njit(cache=True, inline='always')
def beta(e, a, eps):
    """Singularity-free power term ``beta(e)`` (units of ``e``^a)."""
    ae = abs(e)
    sg = 1.0 if e >= 0.0 else -1.0
    if ae >= eps:
        return sg * ae ** a
    r1 = (2.0 - a) * eps ** (a - 1.0)
    r2 = (a - 1.0) * eps ** (a - 2.0)
    return r1 * e + r2 * sg * e * e


@njit(cache=True, inline='always')
def dbeta(e, a, eps):
    """Derivative ``d beta / d e`` (bounded; continuous at ``|e| = eps``)."""
    ae = abs(e)
    if ae >= eps:
        return a * ae ** (a - 1.0)
    r1 = (2.0 - a) * eps ** (a - 1.0)
    r2 = (a - 1.0) * eps ** (a - 2.0)
    return r1 + 2.0 * r2 * ae


@njit(cache=True)
def surface(e, ed, delta, sigma, a, eps):
    """Sliding variable ``s = e' + delta e + sigma beta(e)``."""
    return ed + delta * e + sigma * beta(e, a, eps)


def linear_poles(delta: float, k: float, sigma: float, a: float, eps: float,
                 eta: float = 0.0, phi: float = 1.0) -> tuple:
    """Closed-loop poles (rad/s, as positive numbers) of the linear region.

    Returns ``(k + eta / phi, delta + sigma r1)``.
    """
    r1 = (2.0 - a) * eps ** (a - 1.0)
    return k + eta / phi, delta + sigma * r1
