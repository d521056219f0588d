"""The thrust margin of the reduced-attitude mode in closed form (docs/motor_loss.md#margin).

The relaxed-hover trim at a reduced ``omega_max`` (it exists at 920 rad/s with the
pair well below the limit: the margin is a spin-up matter), the opposite rotor's
thrust that maximises the thrust along the primary axis while the pair is at its
limit (:func:`margin_thrust`), and the allocation's thrust priority at saturation.
"""
from dataclasses import replace
import math

import numpy as np
import pytest

from aftdo_ros.core.controllers.reduced_attitude import ReducedAttitudeController, relaxed_hover
from aftdo_ros.core.controllers.spin_trim import (margin_thrust, opposite_thrust, relaxed_trim,
                                                  sink_arrest_time)
from aftdo_ros.core.plant.rotors import allocation_matrix
from aftdo_ros.core.scenario import load_scenario


@pytest.fixture(scope='module')
def params():
    return load_scenario('paper_a').params


@pytest.mark.parametrize('omega_max', [900.0, 920.0, 948.0])
def test_relaxed_hover_trim_exists_below_the_preset_speed(params, omega_max):
    """The steady trim does not depend on ``omega_max`` (the policy caps the opposite
    rotor by tilt, not by the limit) and needs 828.5 rad/s of the pair: 90 % of
    920 rad/s, 92 % of 900. So a trim exists at 920 rad/s; what the margin decides is
    the spin-up, where the pair alone (``2 F_max``) carries the weight."""
    p = replace(params, omega_max=omega_max)
    h = relaxed_hover(p, (1,))
    assert h['spin'] == pytest.approx(14.54, abs=0.01)
    assert h['f_opp'] == pytest.approx(3.75, abs=0.01)
    assert h['speeds'][1] == pytest.approx(828.5, abs=0.2)
    assert max(h['speeds']) < 0.93 * omega_max
    # along the primary axis the trim carries the weight exactly
    assert float(h['thrusts'].sum()) * h['n_B'][2] == pytest.approx(p.weight, rel=1e-9)
    # the spin-up: the pair at F_max with the opposite rotor off gives 2 k_f w^2
    two_fmax = 2.0 * p.k_f * omega_max ** 2
    assert (two_fmax > p.weight) == (omega_max > 905.0)
    if omega_max == 920.0:
        assert two_fmax / p.weight == pytest.approx(1.035, abs=1e-3)


def _axis_thrust(f_full, a, F):
    return (f_full + F) / math.sqrt(1.0 + (a * F) ** 2)


@pytest.mark.parametrize('f_full, a', [(20.31, 0.78), (20.31, 0.195), (21.57, 0.0638),
                                       (5.0, 2.0)])
def test_margin_thrust_is_the_maximum_of_the_axis_thrust(f_full, a):
    """Closed form against a grid: ``T(F) = (f_full + F) / sqrt(1 + a^2 F^2)`` is largest
    at ``F* = 1 / (f_full a^2)`` with ``T* = sqrt(f_full^2 + 1 / a^2)``."""
    F_s, T_s = margin_thrust(f_full, a)
    assert F_s == pytest.approx(1.0 / (f_full * a * a), rel=1e-12)
    assert T_s == pytest.approx(_axis_thrust(f_full, a, F_s), rel=1e-12)
    grid = np.linspace(0.0, 4.0 * F_s, 40001)
    T = np.array([_axis_thrust(f_full, a, F) for F in grid])
    assert grid[int(np.argmax(T))] == pytest.approx(F_s, rel=1e-3)
    assert T.max() == pytest.approx(T_s, rel=1e-9)
    assert margin_thrust(f_full, 0.0) == (math.inf, math.inf)


def test_tilt_policy_costs_thrust_at_low_spin(params):
    """At low spin the tilt policy (``eps_max`` 0.25 rad) tilts the primary axis for
    almost no opposite thrust (``tan eps = 0.25``): at 920 rad/s and 2-4 rad/s it puts
    ``(2 F_max + F_opp) cos(eps)`` below ``2 F_max`` (1.4-3 %), and the margin
    cap (``f_full``) keeps the thrust that maximises the axis thrust instead. At the
    steady spin the cap is not active (the trim is the policy's)."""
    p = replace(params, omega_max=920.0)
    f_full = 2.0 * p.k_f * 920.0 ** 2
    h_r = p.rotor_inertia * float(p.spin_array @ np.array([0.0, 920.0, 0.0, 920.0]))
    B = allocation_matrix(p)
    for r in (2.0, 4.0):
        f_pol, n_pol = opposite_thrust(p, r, 3, h_r, 0.25, 0.25 * p.weight)
        f_cap, n_cap = opposite_thrust(p, r, 3, h_r, 0.25, 0.25 * p.weight, f_full)
        assert math.tan(math.acos(n_pol[2])) == pytest.approx(0.25, rel=1e-6)   # tan eps
        v = relaxed_trim(p, r, B[1:3, 2], h_r)
        a = float(np.hypot(*v)) / r
        assert f_cap == pytest.approx(margin_thrust(f_full, a)[0], rel=1e-9) and f_cap < f_pol
        assert math.tan(math.acos(n_cap[2])) == pytest.approx(a * f_cap, rel=1e-6)
        t_pol, t_cap = (f_full + f_pol) * n_pol[2], (f_full + f_cap) * n_cap[2]
        assert t_pol < f_full < t_cap
    assert (f_full + f_pol) * n_pol[2] < 0.99 * f_full    # r = 4: 1.4 % lost
    f_pol, _ = opposite_thrust(p, 14.5, 3, h_r, 0.25, 0.25 * p.weight)
    f_cap, _ = opposite_thrust(p, 14.5, 3, h_r, 0.25, 0.25 * p.weight, f_full)
    assert f_cap == f_pol


def test_thrust_priority_keeps_the_collective_and_scales_the_torque(params):
    """Allocation at saturation: torque first (default) puts the collective at the top
    of the interval the full torque allows; with ``thrust_priority`` the collective
    is kept and the torque scaled down until it fits."""
    p = replace(params, omega_max=920.0)
    fm = p.k_f * 920.0 ** 2
    tq = ReducedAttitudeController(p, (1,))
    th = ReducedAttitudeController(p, (1,), {'thrust_priority': True})
    B = allocation_matrix(p)[0:3, [1, 2, 3]]
    f, tx = 2.0 * fm, 0.5                          # both can not be had
    F_tq, F_th = tq._allocate(f, tx, 0.0), th._allocate(f, tx, 0.0)
    w_tq, w_th = B @ F_tq, B @ F_th
    assert w_tq[1] == pytest.approx(tx, abs=1e-9) and w_tq[0] < f - 0.5
    assert w_th[0] == pytest.approx(f, abs=1e-3) and abs(w_th[1]) < 0.1 * tx
    assert np.all(F_th <= fm + 1e-12) and np.all(F_th >= 0.0)
    # a feasible demand is allocated the same way by both
    np.testing.assert_allclose(tq._allocate(15.0, 0.2, 0.05), th._allocate(15.0, 0.2, 0.05))


def test_sink_arrest_bound_crosses_the_loss_rule_at_920_rad_s(params):
    """The optimistic spin-up bound (best axis thrust, fastest spin, no torque): a sink
    of 0.65 m/s at t_f + 0.9 s (the swing's, measured) is stopped after 1.50 s at
    948 rad/s but only after 2.03 s at 920 rad/s, past the 2 s rule; at 920 rad/s
    even 0.5 m/s takes 1.86 s. The bound rises with the sink and falls with
    ``omega_max``."""
    t948 = sink_arrest_time(replace(params, omega_max=948.0), 1, 0.65, 0.9)
    t920 = sink_arrest_time(replace(params, omega_max=920.0), 1, 0.65, 0.9)
    assert t948 == pytest.approx(1.50, abs=0.02) and t920 == pytest.approx(2.03, abs=0.02)
    assert sink_arrest_time(replace(params, omega_max=920.0), 1, 0.5, 0.9) < 2.0 < t920
    assert sink_arrest_time(replace(params, omega_max=920.0), 1, 0.85, 0.9) > t920
    # every rotor the same (the layout is symmetric)
    for m in (2, 3, 4):
        assert sink_arrest_time(replace(params, omega_max=920.0), m, 0.65, 0.9) == \
            pytest.approx(t920, abs=0.01)
    # at 900 rad/s the pair can not hold the weight while the spin is low: later still
    assert sink_arrest_time(replace(params, omega_max=900.0), 1, 0.65, 0.9) > 2.2


def _paper_a(motor, seed, omega_max=None, gains=None, duration=13.0, band=True):
    """Metrics of paper_a with ``motor`` lost (the mode's ``gains``; ``band`` False: the
    isolator's onset band off, ``onset_early`` 0, the isolation these cases were
    designed on)."""
    from aftdo_ros.core import pipeline
    from aftdo_ros.core.controllers import reduced_attitude
    from aftdo_ros.core.diagnosis.isolation import IsolationParams
    from aftdo_ros.core.simulator import simulate
    sc = load_scenario('paper_a', seed=seed, duration=duration, estimator='shared')
    sc = sc.with_overrides(faults=[replace(f, motor=motor) if f.kind == 'motor_failure'
                                   else f for f in sc.faults])
    if omega_max is not None:
        sc = sc.with_overrides(params=replace(sc.params, omega_max=float(omega_max)))
    saved, iso = dict(reduced_attitude.DEFAULT_GAINS), pipeline.isolation_params
    try:
        reduced_attitude.DEFAULT_GAINS.update(gains or {})
        if not band:
            pipeline.isolation_params = lambda cfg: IsolationParams(onset_early=0.0)
        return simulate(sc, 'aftdo').metrics()
    finally:
        pipeline.isolation_params = iso
        reduced_attitude.DEFAULT_GAINS.clear()
        reduced_attitude.DEFAULT_GAINS.update(saved)


@pytest.mark.parametrize('motor, seed, omega_max', [(2, 9, None)])
def test_sink_counted_in_the_tilt_limit_keeps_control(motor, seed, omega_max):
    """The tilt limit's vertical demand includes the sink reserve beyond 0.2 m/s
    (``tilt_sink``, the default): while the vehicle sinks with the pair at its limit
    the position loop may not tilt the thrust away from the vertical. paper_a seed 9
    of motor 2 at the preset's 948 rad/s, flown without the opposite-rotor torque
    weight (``opp_torque_weight`` 1; with it, the default, this run keeps control
    either way: its smaller swing sinks less) and isolated after 20 ms (the isolator's
    onset band off; with it 12 ms, and the smaller swing keeps control either way), keeps
    control with it and trips the 2 s saturation rule without it
    (docs/motor_loss.md#margin)."""
    base = {'opp_torque_weight': 1.0}
    m = _paper_a(motor, seed, omega_max, base, band=False)
    assert m['fault_detected_motors'] == [motor]
    assert m['loss_of_control'] is False, m['loss_of_control_events']
    assert m['max_altitude_loss_m'] < 0.8
    off = _paper_a(motor, seed, omega_max, {**base, 'tilt_sink': False}, band=False)
    assert off['loss_of_control'] is True
    assert 'saturation' in off['loss_of_control_reason']


def test_sink_deadband_closes_once_the_pair_is_at_its_limit(params):
    """The tilt limit's dead band (``tilt_sink_deadband_m_s``, 0.2 m/s) holds while no
    rotor has been at ``F_max`` for ``tilt_sink_sat_s`` (1 s, half the loss rule) in a
    row and is 0 from then on; the count restarts when every rotor leaves the limit
    (driven by the mode's own allocation in :meth:`update`)."""
    ctrl = ReducedAttitudeController(replace(params, omega_max=920.0), (1,))
    assert ctrl.gains['tilt_sink_sat_s'] == 1.0
    assert ctrl.sink_deadband() == 0.2
    ctrl.t_sat = 0.99
    assert ctrl.sink_deadband() == 0.2
    ctrl.t_sat = 1.0
    assert ctrl.sink_deadband() == 0.0
    # the count from the allocation: a collective above what the rotors give saturates
    y = np.zeros(13)
    y[9] = 1.0
    ctrl = ReducedAttitudeController(replace(params, omega_max=920.0), (1,))
    for _ in range(250):
        ctrl.update(0.004, y, None, np.array([0.0, 0.0, 1.0]), 2.0 * params.weight)
    assert ctrl.t_sat == pytest.approx(1.0, abs=0.005) and ctrl.sink_deadband() == 0.0
    ctrl.update(0.004, y, None, np.array([0.0, 0.0, 1.0]), 0.5 * params.weight)
    assert ctrl.t_sat == 0.0 and ctrl.sink_deadband() == 0.2


def test_whole_sink_counted_at_the_limit_keeps_control_at_920_rad_s():
    """paper_a seed 3 of motor 2 at 920 rad/s: with the dead band held while the pair
    stays at its limit (``tilt_sink_sat_s`` off) the tilt limit lets the position loop
    tilt at a sink of 0.13 m/s, 1.7 s after the switch, the pair stays at its limit
    and the 2 s rule fires; counting the whole sink once the pair has been at its
    limit for 1 s keeps control (docs/motor_loss.md#how-soon-a-sink-can-be-stopped)."""
    m = _paper_a(2, 3, 920.0)
    assert m['fault_detected_motors'] == [2]
    assert m['loss_of_control'] is False, m['loss_of_control_events']
    assert m['max_altitude_loss_m'] < 0.8
    off = _paper_a(2, 3, 920.0, {'tilt_sink_sat_s': math.inf})
    assert off['loss_of_control'] is True
    assert 'saturation' in off['loss_of_control_reason']


def test_margin_figure_boundary_needs_every_sample_kept():
    """The campaign flies several samples per grid point: the boundary is the smallest
    ``omega_max`` from which every larger one kept control in *every* sample, so a
    point with one sample lost is not on it (bench/motor_loss_margin_figure.py)."""
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parents[1] / 'bench' / 'motor_loss_margin_figure.py'
    spec = importlib.util.spec_from_file_location('motor_loss_margin_figure', path)
    fig = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fig)

    def row(w, lost):
        return {'omega_max': w, 'motor': 1, 'wind_speed': 0.0, 'loss_of_control': lost}
    rows = [row(920.0, True), row(920.0, False), row(948.0, False), row(948.0, False),
            row(948.0, True), row(980.0, False), row(980.0, False), row(980.0, False)]
    assert fig.kept(rows, 1, 0.0) == {920.0: (1, 2), 948.0: (2, 3), 980.0: (3, 3)}
    assert fig.boundary(rows, 1, 0.0) == 980.0
    rows[4]['loss_of_control'] = False
    assert fig.boundary(rows, 1, 0.0) == 948.0
    assert fig.boundary(rows, 2, 0.0) is None


def test_opposite_torque_weight_brakes_the_swing_through_the_pair(params):
    """``opp_torque_weight`` (100 by default, 1 off) weighs the opposite rotor's torque
    axis in the spin-up LQR design: motor 1 lost, at spin 0 the design without it
    answers the swing rate ``q`` (about the lost arm's axis) with a pitch torque the
    opposite rotor cannot give that way and almost no roll torque; with it, with the
    pair's roll torque (the rotor momentum couples ``p`` into ``q``) and little pitch
    torque. Once spun (``r_spun``) both designs are the same."""
    hr = params.rotor_inertia * -2.0 * 930.0
    n_B = np.array([0.0, 0.0, 1.0])
    on = ReducedAttitudeController(params, (1,))
    assert on.gains['opp_torque_weight'] == 100.0
    off = ReducedAttitudeController(params, (1,), {'opp_torque_weight': 1.0})
    K0, K = off._gain(0.004, 0.0, n_B, hr), on._gain(0.004, 0.0, n_B, hr)
    assert abs(K0[0, 1]) < 0.1 and K0[1, 1] > 1.0
    assert K[0, 1] < -0.3 and abs(K[1, 1]) < 0.3
    assert np.allclose(on._gain(0.004, 9.0, n_B, hr), off._gain(0.004, 9.0, n_B, hr))


def test_opposite_torque_weight_shrinks_the_swing():
    """paper_a seed 9 of motor 2 at the preset's 948 rad/s (the largest swing of the
    every-rotor table before the isolator's onset band; flown with the band off, isolated
    after 20 ms): with the opposite rotor's torque weighed in the spin-up design
    (``opp_torque_weight`` 100, the default) the horizontal peak from t_f is 4.47 m and
    the altitude loss 0.346 m, without it (1) 5.22 m and 0.451 m
    (docs/motor_loss.md#which-runs-920-rads-loses-and-what-decides-them)."""
    on = _paper_a(2, 9, band=False)
    assert on['fault_detected_motors'] == [2] and on['loss_of_control'] is False
    off = _paper_a(2, 9, gains={'opp_torque_weight': 1.0}, band=False)
    assert off['loss_of_control'] is False
    assert on['horizontal_error_peak_m'] < 4.8 < off['horizontal_error_peak_m']
    assert on['max_altitude_loss_m'] < 0.4 < off['max_altitude_loss_m']


def test_sink_gain_keeps_the_hardest_920_rad_s_run():
    """paper_a seed 7 of motor 4 at 920 rad/s, isolated after 12 ms (the onset band): the
    climb-back reserve's sink gain ``sink_gain_s_m`` 1.0 s/m (the default) keeps control,
    0.5 s/m trips the 2 s saturation rule
    (docs/motor_loss.md#which-runs-920-rads-loses-and-what-decides-them)."""
    m = _paper_a(4, 7, 920.0, duration=11.2)
    assert m['fault_detected_motors'] == [4]
    assert m['fault_detection_delay_s'] == pytest.approx(0.012, abs=1e-9)
    assert m['loss_of_control'] is False, m['loss_of_control_events']
    off = _paper_a(4, 7, 920.0, {'sink_gain_s_m': 0.5}, duration=11.2)
    assert off['loss_of_control'] is True
    assert 'saturation' in off['loss_of_control_reason']
