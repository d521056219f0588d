"""The vehicle's URDF and its rotor frames, built from the preset (pure Python + numpy).

Frames (REP 103 / REP 105): ``base_link`` is the body, FLU (x forward, y
left, z up), at the centre of mass; ``arm_i`` (fixed) points from the centre
to rotor i; ``rotor_i`` (continuous joint ``rotor_i_joint`` about body +z,
at the hub) carries the propeller. A namespace prefixes every frame
(``uav2/base_link``), as the live ``/tf`` does. The joint angle follows
``sim/rotor_speed``: ``theta_i += s_i omega_i Tc`` per control tick, with the
spin ``s_i`` (+1 CCW seen from above) of the preset, wrapped to ``[-pi, pi)``.
"""
import math
from typing import List, Sequence, Tuple
from xml.sax.saxutils import quoteattr

import numpy as np

#: names of the rotor joints, motor1..motor4 order
ROTOR_JOINTS = ('rotor_1_joint', 'rotor_2_joint', 'rotor_3_joint', 'rotor_4_joint')
ROTOR_LINKS = ('rotor_1', 'rotor_2', 'rotor_3', 'rotor_4')
ARM_LINKS = ('arm_1', 'arm_2', 'arm_3', 'arm_4')


def _f(x: float) -> str:
    return f'{float(x):.6g}'


def _origin(xyz: Sequence[float], rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> str:
    return (f'<origin xyz="{" ".join(_f(v) for v in xyz)}" '
            f'rpy="{" ".join(_f(v) for v in rpy)}"/>')


def _link(name: str, visual: str, colour: str, mass: float, inertia: Sequence[float],
          origin: str = '') -> str:
    ixx, iyy, izz = (max(float(v), 1e-9) for v in inertia)
    return (f'  <link name={quoteattr(name)}>\n'
            f'    <visual>{origin}<geometry>{visual}</geometry>'
            f'<material name="{colour}"/></visual>\n'
            f'    <inertial><mass value="{_f(mass)}"/>'
            f'<inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" '
            f'izz="{_f(izz)}"/></inertial>\n'
            '  </link>\n')


def quadrotor_urdf(rotors: np.ndarray, mass: float, inertia: Sequence[float],
                   prefix: str = '', name: str = 'aftdo_quadrotor') -> str:
    """Return the URDF text of the quadrotor.

    Parameters
    ----------
    rotors : (4, 3) array
        Rotor hub positions in ``base_link`` (FLU), m (``core.plant.rotors.rotor_positions``).
    mass : float
        Vehicle mass, kg (on ``base_link``).
    inertia : sequence of 3 float
        Principal inertia ``[Ix, Iy, Iz]`` about ``base_link``, kg m^2.
    prefix : str
        Frame prefix (``''`` or ``'uav2/'``) of every link.
    name : str
        Robot name.

    Returns
    -------
    str
        URDF XML: ``base_link``, four fixed ``arm_i`` links and four
        ``rotor_i`` links on continuous joints about +z.
    """
    r = np.asarray(rotors, dtype=float).reshape(4, 3)
    arm = float(np.max(np.linalg.norm(r[:, :2], axis=1)))
    body = 0.35 * arm
    prop = 0.45 * arm
    out = ['<?xml version="1.0"?>\n', f'<robot name={quoteattr(name)}>\n',
           '  <material name="body"><color rgba="0.15 0.15 0.18 1"/></material>\n',
           '  <material name="arm"><color rgba="0.35 0.35 0.4 1"/></material>\n',
           '  <material name="front"><color rgba="0.85 0.2 0.15 0.8"/></material>\n',
           '  <material name="prop"><color rgba="0.2 0.5 0.9 0.8"/></material>\n']
    out.append(_link(prefix + 'base_link',
                     f'<box size="{_f(body)} {_f(body)} {_f(0.3 * body)}"/>', 'body',
                     mass, inertia))
    for i in range(4):
        x, y, z = r[i]
        length = math.hypot(x, y)
        yaw = math.atan2(y, x)
        colour = 'front' if x > 1e-9 and abs(y) < abs(x) + 1e-9 else 'prop'
        # arm: a bar from the centre to the hub, its frame at the centre pointing at rotor i
        out.append(_link(prefix + ARM_LINKS[i],
                         f'<box size="{_f(length)} {_f(0.08 * arm)} {_f(0.04 * arm)}"/>',
                         'arm', 1e-3, (1e-6, 1e-6, 1e-6),
                         origin=_origin((0.5 * length, 0.0, 0.0))))
        out.append(f'  <joint name={quoteattr(f"arm_{i + 1}_joint")} type="fixed">'
                   f'<parent link={quoteattr(prefix + "base_link")}/>'
                   f'<child link={quoteattr(prefix + ARM_LINKS[i])}/>'
                   f'{_origin((0.0, 0.0, 0.0), (0.0, 0.0, yaw))}</joint>\n')
        # rotor: a flat disc with a blade bar (so its spin shows), at the hub
        out.append(_link(prefix + ROTOR_LINKS[i],
                         f'<cylinder radius="{_f(prop)}" length="{_f(0.01 * arm)}"/>',
                         colour, 1e-3, (1e-6, 1e-6, 1e-6)))
        out.append(f'  <joint name={quoteattr(ROTOR_JOINTS[i])} type="continuous">'
                   f'<parent link={quoteattr(prefix + ARM_LINKS[i])}/>'
                   f'<child link={quoteattr(prefix + ROTOR_LINKS[i])}/>'
                   f'{_origin((length, 0.0, 0.04 * arm + float(z)), (0.0, 0.0, -yaw))}'
                   '<axis xyz="0 0 1"/></joint>\n')
        blade = prefix + ROTOR_LINKS[i] + '_blade'
        out.append(_link(blade, f'<box size="{_f(2 * prop)} {_f(0.1 * prop)} '
                                f'{_f(0.02 * arm)}"/>', 'arm', 1e-4, (1e-7, 1e-7, 1e-7)))
        out.append(f'  <joint name={quoteattr(f"rotor_{i + 1}_blade_joint")} type="fixed">'
                   f'<parent link={quoteattr(prefix + ROTOR_LINKS[i])}/>'
                   f'<child link={quoteattr(blade)}/>'
                   f'{_origin((0.0, 0.0, 0.01 * arm))}</joint>\n')
    out.append('</robot>\n')
    return ''.join(out)


def static_transforms(rotors: np.ndarray,
                      prefix: str = '') -> List[Tuple[str, str, tuple, tuple]]:
    """Return the fixed joints of :func:`quadrotor_urdf` as transforms (for ``/tf_static``).

    Returns
    -------
    list of (parent, child, xyz, quaternion xyzw)
        ``base_link -> arm_i`` (yaw towards rotor i) and ``rotor_i -> rotor_i_blade``, m.
    """
    r = np.asarray(rotors, dtype=float).reshape(4, 3)
    arm = float(np.max(np.linalg.norm(r[:, :2], axis=1)))
    out = []
    for i in range(4):
        yaw = math.atan2(r[i, 1], r[i, 0])
        out.append((prefix + 'base_link', prefix + ARM_LINKS[i], (0.0, 0.0, 0.0),
                    yaw_quaternion(yaw)))
        out.append((prefix + ROTOR_LINKS[i], prefix + ROTOR_LINKS[i] + '_blade',
                    (0.0, 0.0, 0.01 * arm), (0.0, 0.0, 0.0, 1.0)))
    return out


def rotor_offsets(rotors: np.ndarray, prefix: str = '') -> List[Tuple[str, str, tuple, float]]:
    """Return ``(parent, child, xyz, yaw0)`` of each rotor joint (``arm_i -> rotor_i``).

    ``yaw0`` (rad) turns the rotor frame back to the body's heading at angle 0.
    """
    r = np.asarray(rotors, dtype=float).reshape(4, 3)
    arm = float(np.max(np.linalg.norm(r[:, :2], axis=1)))
    out = []
    for i in range(4):
        length = math.hypot(r[i, 0], r[i, 1])
        yaw = math.atan2(r[i, 1], r[i, 0])
        out.append((prefix + ARM_LINKS[i], prefix + ROTOR_LINKS[i],
                    (length, 0.0, 0.04 * arm + float(r[i, 2])), -yaw))
    return out


def yaw_quaternion(yaw: float) -> Tuple[float, float, float, float]:
    """Return the quaternion ``[x, y, z, w]`` of a rotation by ``yaw`` rad about +z."""
    return (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def advance_rotor_angles(theta: np.ndarray, omega: np.ndarray, spin: np.ndarray,
                         dt: float) -> np.ndarray:
    """Return the rotor joint angles after ``dt`` s at speeds ``omega``.

    Parameters
    ----------
    theta : (4,) array
        Joint angles, rad.
    omega : (4,) array
        Rotor speeds (``sim/rotor_speed``), rad/s, >= 0.
    spin : (4,) array
        +1 (CCW seen from above, +z) or -1 (CW) per rotor.
    dt : float
        Time step, s.

    Returns
    -------
    (4,) array
        ``theta + spin omega dt`` wrapped to ``[-pi, pi)``, rad.
    """
    th = np.asarray(theta, dtype=float) + np.asarray(spin, dtype=float) * np.asarray(
        omega, dtype=float) * float(dt)
    return (th + math.pi) % (2.0 * math.pi) - math.pi
