"""Quadrotor plant: parameters and presets, rotor allocation, RK4 rigid-body model.

Public API::

    from aftdo_ros.core.plant import (VehicleParams, load_preset, Quadrotor, hover_state,
                                      nominal_accel, true_accel, disturbance,
                                      allocation_matrix, Allocator)
"""
from aftdo_ros.core.plant.params import DEFAULT_PRESET, VehicleParams, load_preset
from aftdo_ros.core.plant.quadrotor import (Quadrotor, derivative, disturbance, hover_state,
                                            nominal_accel, pack_params, rk4_step_reference,
                                            true_accel)
from aftdo_ros.core.plant.rotors import (Allocator, allocate, allocation_matrix,
                                         allocation_matrix_inv, rotor_positions,
                                         speeds_from_thrusts, thrusts_from_speeds,
                                         wrench_from_speeds, wrench_from_thrusts)

__all__ = [
    'DEFAULT_PRESET', 'VehicleParams', 'load_preset', 'Quadrotor', 'derivative',
    'disturbance', 'hover_state', 'nominal_accel', 'pack_params', 'rk4_step_reference',
    'true_accel', 'Allocator', 'allocate', 'allocation_matrix', 'allocation_matrix_inv',
    'rotor_positions', 'speeds_from_thrusts', 'thrusts_from_speeds', 'wrench_from_speeds',
    'wrench_from_thrusts',
]
