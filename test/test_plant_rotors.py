"""Allocation matrix (both layouts), wrench and thrust/speed conversions, clip allocation."""
import math

import numpy as np
import pytest

from aftdo_ros.core.plant import (Allocator, allocate, allocation_matrix, allocation_matrix_inv,
                                  load_preset, speeds_from_thrusts, thrusts_from_speeds,
                                  wrench_from_speeds, wrench_from_thrusts)


def test_plus_matrix_is_control_md():
    """f_T = sum F, tau_x = l (F2 - F4), tau_y = l (F3 - F1), tau_z = c (-F1 + F2 - F3 + F4)."""
    p = load_preset('realistic')
    l, c = p.arm_length, p.c  # noqa: E741
    B = np.array([[1, 1, 1, 1], [0, l, 0, -l], [-l, 0, l, 0], [-c, c, -c, c]], dtype=float)
    np.testing.assert_allclose(allocation_matrix(p), B, atol=1e-15)
    F = np.array([1.0, 2.0, 3.0, 4.5])
    np.testing.assert_allclose(wrench_from_thrusts(p, F),
                               [10.5, l * (2 - 4.5), l * (3 - 1), c * (-1 + 2 - 3 + 4.5)])


def test_x_matrix():
    """'x': 1 front-left, 2 back-left, 3 back-right, 4 front-right, a = l / sqrt 2."""
    p = load_preset('realistic', overrides={'layout': 'x'})
    a, c = p.arm_length / math.sqrt(2.0), p.c
    B = np.array([[1, 1, 1, 1], [a, a, -a, -a], [-a, a, a, -a], [-c, c, -c, c]])
    np.testing.assert_allclose(allocation_matrix(p), B, atol=1e-15)


@pytest.mark.parametrize('layout', ['plus', 'x'])
def test_allocation_round_trip_and_clip(layout):
    p = load_preset('realistic', overrides={'layout': layout})
    np.testing.assert_allclose(allocation_matrix_inv(p) @ allocation_matrix(p), np.eye(4),
                               atol=1e-12)
    alloc = Allocator(p)
    tau = np.array([0.2, -0.3, 0.02])
    w = alloc.speeds(p.weight, tau)
    np.testing.assert_allclose(wrench_from_speeds(p, w), [p.weight, *tau], rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_allclose(allocate(p, p.weight, tau), w)
    # hover: all equal at the hover speed
    np.testing.assert_allclose(alloc.speeds(p.weight, np.zeros(3)), p.hover_speed, rtol=1e-12)
    # saturation: thrusts clipped to [0, F_max], speeds within [0, omega_max]
    F = alloc.thrusts(4 * p.f_max * 1.5, np.zeros(3))
    np.testing.assert_allclose(F, p.f_max)
    F = alloc.thrusts(0.0, np.array([5.0, 0.0, 0.0]))
    assert np.all(F >= 0.0) and np.any(F == 0.0)
    assert np.all(alloc.speeds(0.0, np.array([50.0, 50.0, 5.0])) <= p.omega_max)


def test_thrust_speed_conversions():
    p = load_preset('paper')
    w = np.array([0.0, 100.0, 500.0, 900.0])
    F = thrusts_from_speeds(p, w)
    np.testing.assert_allclose(F, p.k_f * w ** 2)
    np.testing.assert_allclose(speeds_from_thrusts(p, F), w)
    np.testing.assert_array_equal(speeds_from_thrusts(p, [-1.0, 0.0, 0.0, 0.0]), 0.0)
