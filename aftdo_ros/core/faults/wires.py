"""The injector's per-tick arithmetic on the wires, compiled (``stages``, ``actuator``).

- :func:`actuate_kernel`: the speed-effectiveness faults on the rotor commands
  (``alpha`` times the command, in schedule order) and the speed clip;
- :func:`offsets_kernel`: the additive sensor faults on the measured state.
"""
from numba import njit


@njit(cache=True, inline='always')
def actuate_kernel(cmd, a_mot, alpha, w_lo, w_hi, app):
    """``app`` (4,) <- ``cmd`` (4,) rad/s times ``alpha[a]`` on motor ``a_mot[a]``
    (0..3) in schedule order, then clipped to ``[w_lo, w_hi]`` (rad/s)."""
    for i in range(4):
        app[i] = cmd[i]
    for a in range(len(a_mot)):
        app[a_mot[a]] *= alpha[a]
    for i in range(4):
        app[i] = min(max(app[i], w_lo), w_hi)


@njit(cache=True, inline='always')
def offsets_kernel(y, s_idx, s_on, s_off):
    """``y[s_idx[s]] += s_off[s]`` where ``s_on[s]``, in schedule order (the additive
    sensor faults, units of the channel)."""
    for s in range(s_idx.shape[0]):
        if s_on[s]:
            y[s_idx[s]] += s_off[s]
