"""Which message types the recorder records: the topic table's and an allowlist of packages.

Nothing else is imported: a remote participant on the domain cannot make the
recorder import a module by advertising a type (:func:`type_refusal`).
"""
import importlib
import re
from typing import Optional

from aftdo_ros import topics
from aftdo_ros.core.errors import ConfigError

#: Interface packages whose message types are recorded (the graph's own types, from
#: :mod:`aftdo_ros.topics`, always are): the standard ROS 2 interface packages.
STANDARD_PACKAGES = (
    'action_msgs', 'actionlib_msgs', 'builtin_interfaces', 'diagnostic_msgs',
    'geometry_msgs', 'lifecycle_msgs', 'nav_msgs', 'rcl_interfaces', 'rosgraph_msgs',
    'sensor_msgs', 'shape_msgs', 'statistics_msgs', 'std_msgs', 'stereo_msgs', 'tf2_msgs',
    'trajectory_msgs', 'type_description_interfaces', 'unique_identifier_msgs',
    'visualization_msgs')
_TYPE_RE = re.compile(r'^([a-z][a-z0-9_]*)/msg/([A-Z][A-Za-z0-9]*)$')


def type_refusal(type_name: str, packages=STANDARD_PACKAGES) -> Optional[str]:
    """Return why ``type_name`` may not be recorded, or None when it may.

    Allowed: every type of the topic table (:mod:`aftdo_ros.topics`) and any
    well-formed ``pkg/msg/Type`` of an allowlisted interface package
    (``packages``). Nothing else is imported: a remote participant on the
    domain cannot make the recorder import a module by advertising a type.
    """
    if type_name in {t.type_name for t in topics.TOPICS}:
        return None
    m = _TYPE_RE.match(str(type_name))
    if m is None:
        return f'type {str(type_name)[:120]!r} is not a pkg/msg/Type name'
    if m.group(1) not in packages:
        return (f'type {type_name!r}: package {m.group(1)!r} is not in the allowlist '
                '(parameter allowed_packages)')
    return None


def message_class(type_name: str, packages=STANDARD_PACKAGES):
    """Return the Python message class for ``'pkg/msg/Type'`` of an allowed package."""
    why = type_refusal(type_name, packages)
    if why is not None:
        raise ConfigError(why)
    parts = type_name.split('/')
    module = importlib.import_module(f'{parts[0]}.{parts[1]}')
    return getattr(module, parts[2])
