"""``/tf`` for bags: the vehicle's true and measured pose as ``tf2_msgs/msg/TFMessage``.

The live graph cannot publish ``tf2_msgs`` (no pip wheel), so the bag writers
derive ``/tf`` from the odometry they record: every ``sim/odom`` message (the
plant's true state) gives ``odom -> base_link``, every ``sensors/odom``
message (the measured state the controllers see) ``odom ->
base_link_measured`` (REP 105 frame names), with the odometry's stamp, log
time and pose. Under a namespace the frames carry it as a prefix
(``/uav2/sim/odom`` -> ``uav2/odom -> uav2/base_link``), so several vehicles
share one ``/tf`` tree. The schema text and type hash come from
:mod:`aftdo_ros.recording.schemas` (embedded), the CDR from
:func:`aftdo_ros.recording.cdr.tf_message`.
"""
from typing import Optional, Sequence, Tuple

from aftdo_ros import topics
from aftdo_ros.recording import cdr
from aftdo_ros.recording import qos as qosmod

TF_TOPIC = topics.TF.name
TF_TYPE = topics.TF.type_name
# Odometry topic (relative name) -> child frame of its transform.
CHILD_FRAMES = {topics.SIM_ODOM.name: topics.FRAME_BODY,
                topics.SENSORS_ODOM.name: topics.FRAME_BODY_MEASURED}


def tf_qos_yaml() -> str:
    """Return the ``offered_qos_profiles`` YAML recorded for ``/tf`` (the table's profile)."""
    return qosmod.profiles_to_yaml([topics.qos_profile(topics.TF)])


def split_odometry_topic(name: str) -> Optional[Tuple[str, str]]:
    """Return ``(frame prefix, child frame)`` when ``name`` is a vehicle odometry topic.

    ``'/sim/odom'`` -> ``('', 'base_link')``; ``'/uav2/sensors/odom'`` ->
    ``('uav2/', 'base_link_measured')``; other names -> None.
    """
    for rel, child in CHILD_FRAMES.items():
        if name == '/' + rel:
            return '', child
        if name.endswith('/' + rel):
            ns = name[:-len(rel) - 1].strip('/')
            return (ns + '/' if ns else ''), child
    return None


def frames(prefix: str, child: str) -> Tuple[str, str]:
    """Return the ``(parent, child)`` frame ids of a vehicle under frame ``prefix``."""
    return prefix + topics.FRAME_WORLD, prefix + child


def tf_from_pose(stamp_ns: int, prefix: str, child: str, position: Sequence[float],
                 orientation: Sequence[float]) -> bytes:
    """Return the TFMessage CDR of one transform ``odom -> child`` under ``prefix``.

    Parameters
    ----------
    stamp_ns : int
        Header stamp, ns.
    prefix, child : str
        Frame prefix (``''`` or ``'uav2/'``) and child frame (``base_link`` ...).
    position : sequence of 3 float
        Translation, m, in ``odom``.
    orientation : sequence of 4 float
        Rotation body -> ``odom``, ``[x, y, z, w]``.
    """
    parent, child_id = frames(prefix, child)
    return cdr.tf_message([(stamp_ns, parent, child_id, position, orientation)])


def tf_from_odometry_cdr(topic_name: str, data: bytes) -> Optional[bytes]:
    """Return the ``/tf`` CDR derived from a raw odometry message of ``topic_name``.

    None when the topic is not a vehicle odometry topic or the buffer does not
    decode (the odometry itself is still recorded).
    """
    split = split_odometry_topic(topic_name)
    if split is None:
        return None
    try:
        stamp, _frame, _child, pos, ori = cdr.odometry_pose(data)
    except ValueError:
        return None
    return tf_from_pose(stamp, split[0], split[1], pos, ori)
