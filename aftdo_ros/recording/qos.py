"""QoS profiles <-> the rosbag2 (Jazzy, metadata version 9) ``offered_qos_profiles`` YAML.

rosbag2 stores the publishers' offered QoS of a topic as a YAML list of maps
(``history``, ``depth``, ``reliability``, ``durability``, ``deadline``,
``lifespan``, ``liveliness``, ``liveliness_lease_duration``,
``avoid_ros_namespace_conventions``), policies as lower-case rmw names
(``keep_last``, ``reliable``, ``transient_local``, ``automatic``...), durations
as ``{sec, nsec}``. The same text goes into the MCAP channel metadata and,
parsed, into ``metadata.yaml``; rosbags yields nothing for a topic whose two
copies differ, so both are produced from :func:`dump_profiles` here.

Only :func:`profile_from_dict` and :func:`adapt_request_to_offers` need rclpy
(imported lazily), so bag writing and reading work without it.
"""
from typing import Iterable, List, Optional

import yaml

from aftdo_ros.core.checks import is_int
from aftdo_ros.core.errors import ConfigError

# RMW_DURATION_INFINITE as rmw reports it: {sec: 9223372036, nsec: 854775807}.
INFINITE_NS = 9223372036854775807

KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
        'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
_POLICIES = {
    'history': ('system_default', 'keep_last', 'keep_all', 'unknown'),
    'reliability': ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available'),
    'durability': ('system_default', 'transient_local', 'volatile', 'unknown',
                   'best_available'),
    'liveliness': ('system_default', 'automatic', 'manual_by_topic', 'unknown',
                   'best_available'),
}
_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')


def _ns_to_time(ns: int) -> dict:
    ns = int(ns)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def profile_dict(history: str = 'keep_last', depth: int = 10, reliability: str = 'reliable',
                 durability: str = 'volatile', deadline_ns: int = 0, lifespan_ns: int = 0,
                 liveliness: str = 'automatic', liveliness_lease_duration_ns: int = 0,
                 avoid_ros_namespace_conventions: bool = False) -> dict:
    """Return one QoS profile as the rosbag2 map (policies lower-case, durations in ns).

    Durations are nanoseconds (0 = unspecified, :data:`INFINITE_NS` = infinite).
    """
    d = {'history': history, 'depth': int(depth), 'reliability': reliability,
         'durability': durability, 'deadline': _ns_to_time(deadline_ns),
         'lifespan': _ns_to_time(lifespan_ns), 'liveliness': liveliness,
         'liveliness_lease_duration': _ns_to_time(liveliness_lease_duration_ns),
         'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions)}
    return validate_dict(d)


def validate_dict(d: dict) -> dict:
    """Check a profile map and return it normalised (keys in rosbag2 order).

    Raises
    ------
    ConfigError
        Naming the missing or bad field.
    """
    if not isinstance(d, dict):
        raise ConfigError(f'offered_qos_profiles: each profile must be a map, got {d!r}')
    out = {}
    for key in KEYS:
        if key not in d:
            raise ConfigError(f'offered_qos_profiles: missing field {key!r}')
        value = d[key]
        if key in _POLICIES:
            if is_int(value):
                names = _POLICIES[key]
                value = names[value] if 0 <= value < len(names) else 'unknown'
            value = str(value).lower()
            if value not in _POLICIES[key]:
                raise ConfigError(f'offered_qos_profiles: {key}: unknown policy {value!r}')
        elif key in _DURATIONS:
            if not isinstance(value, dict) or 'sec' not in value or 'nsec' not in value:
                raise ConfigError(f'offered_qos_profiles: {key}: expected {{sec, nsec}}')
            value = {'sec': int(value['sec']), 'nsec': int(value['nsec'])}
        elif key == 'depth':
            value = int(value)
        else:
            value = bool(value)
        out[key] = value
    return out


def profile_to_dict(profile) -> dict:
    """Convert an rclpy ``QoSProfile`` (or anything with its attributes) to the rosbag2 map."""
    def dur(value) -> int:
        return int(getattr(value, 'nanoseconds', value))

    def pol(value) -> str:
        return getattr(value, 'name', str(value)).lower()

    return profile_dict(
        history=pol(profile.history), depth=profile.depth,
        reliability=pol(profile.reliability), durability=pol(profile.durability),
        deadline_ns=dur(profile.deadline), lifespan_ns=dur(profile.lifespan),
        liveliness=pol(profile.liveliness),
        liveliness_lease_duration_ns=dur(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


def dump_profiles(profiles: Iterable[dict], indent: int = 0) -> str:
    """Return the YAML text of a list of profile maps, as yaml-cpp emits it.

    No trailing newline; ``''`` for an empty list. ``indent`` spaces prefix every
    line (for embedding in ``metadata.yaml``).
    """
    pad = ' ' * indent
    lines = []
    for prof in profiles:
        prof = validate_dict(prof)
        first = True
        for key in KEYS:
            lead = pad + ('- ' if first else '  ')
            first = False
            value = prof[key]
            if isinstance(value, dict):
                lines.append(f'{lead}{key}:')
                lines.append(f'{pad}    sec: {value["sec"]}')
                lines.append(f'{pad}    nsec: {value["nsec"]}')
            elif isinstance(value, bool):
                lines.append(f'{lead}{key}: {"true" if value else "false"}')
            else:
                lines.append(f'{lead}{key}: {value}')
    return '\n'.join(lines)


def load_profiles(text: Optional[str]) -> List[dict]:
    """Parse ``offered_qos_profiles`` YAML text (or None/'') into a list of profile maps.

    Raises
    ------
    ConfigError
        If the text is not a YAML list of valid profiles.
    """
    if text is None or not str(text).strip():
        return []
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f'offered_qos_profiles: not valid YAML: {exc}') from None
    if data is None:
        return []
    if not isinstance(data, list):
        raise ConfigError('offered_qos_profiles: expected a YAML list of profiles')
    return [validate_dict(d) for d in data]


# rmw enum values: the integer form of metadata version <= 8 (Humble, Iron) and the
# policy names of version 9 (Jazzy).
RMW_ENUMS = {
    'history': {'system_default': 0, 'keep_last': 1, 'keep_all': 2, 'unknown': 3},
    'reliability': {'system_default': 0, 'reliable': 1, 'best_effort': 2, 'unknown': 3,
                    'best_available': 4},
    'durability': {'system_default': 0, 'transient_local': 1, 'volatile': 2, 'unknown': 3,
                   'best_available': 4},
    'liveliness': {'system_default': 0, 'automatic': 1, 'manual_by_topic': 3, 'unknown': 4,
                   'best_available': 5},
}


def dump_profiles_v8(profiles: Iterable[dict]) -> str:
    """Return the ``offered_qos_profiles`` text of metadata version <= 8 (integer policies).

    Humble's and Iron's rosbag2 read the profiles as a YAML *string* holding a
    list whose policies are rmw enum integers (``history: 1``,
    ``reliability: 1``...); Jazzy reads that form too for a version 8 bag.
    Same layout as :func:`dump_profiles` otherwise.
    """
    out = []
    for prof in profiles:
        prof = dict(validate_dict(prof))
        for key, table in RMW_ENUMS.items():
            prof[key] = table[prof[key]]
        out.append(prof)
    return dump_profiles_raw(out)


def dump_profiles_raw(profiles: Iterable[dict]) -> str:
    """Like :func:`dump_profiles` without validation (already-converted maps)."""
    lines = []
    for prof in profiles:
        first = True
        for key in KEYS:
            lead = '- ' if first else '  '
            first = False
            value = prof[key]
            if isinstance(value, dict):
                lines += [f'{lead}{key}:', f'    sec: {value["sec"]}',
                          f'    nsec: {value["nsec"]}']
            elif isinstance(value, bool):
                lines.append(f'{lead}{key}: {"true" if value else "false"}')
            else:
                lines.append(f'{lead}{key}: {value}')
    return '\n'.join(lines)


def normalise_yaml(text: Optional[str]) -> str:
    """Return ``text`` re-emitted canonically by :func:`dump_profiles`."""
    return dump_profiles(load_profiles(text))


def profiles_to_yaml(profiles: Iterable) -> str:
    """Return the rosbag2 YAML text for rclpy ``QoSProfile`` objects."""
    return dump_profiles(profile_to_dict(p) for p in profiles)


def profile_from_dict(d: dict):
    """Return an rclpy ``QoSProfile`` for a profile map (needs rclpy)."""
    from rclpy import duration, qos as rq   # rclpy: bag reading and writing work without it
    d = validate_dict(d)

    def dur(t: dict) -> duration.Duration:
        return duration.Duration(seconds=t['sec'], nanoseconds=t['nsec'])

    return rq.QoSProfile(
        history=rq.HistoryPolicy[d['history'].upper()], depth=max(d['depth'], 1),
        reliability=rq.ReliabilityPolicy[d['reliability'].upper()],
        durability=rq.DurabilityPolicy[d['durability'].upper()],
        deadline=dur(d['deadline']), lifespan=dur(d['lifespan']),
        liveliness=rq.LivelinessPolicy[d['liveliness'].upper()],
        liveliness_lease_duration=dur(d['liveliness_lease_duration']),
        avoid_ros_namespace_conventions=d['avoid_ros_namespace_conventions'])


def adapt_request_to_offers(offers: List, depth: int = 1000):
    """Return the subscription QoS that rosbag2 requests for a topic's publishers' offers.

    Reliable only if every publisher is reliable, transient local only if every
    publisher is; keep-last history of ``depth``; deadline and liveliness left
    unspecified (always compatible).

    Parameters
    ----------
    offers : list of rclpy QoSProfile
        The publishers' offered profiles (``TopicEndpointInfo.qos_profile``).
    depth : int
        History depth of the subscription (>= 1).
    """
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,   # as above
                           ReliabilityPolicy)
    reliable = bool(offers) and all(
        o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = bool(offers) and all(
        o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(int(depth), 1),
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                    else DurabilityPolicy.VOLATILE))
