"""Exact-length CDR serialization of rclpy messages for bags.

``rclpy.serialization.serialize_message`` (Jazzy wheels, Fast DDS) returns a
buffer longer than the serialized message for some types (for example
``sensor_msgs/JointState``: 44 bytes for an empty message whose CDR is 36
bytes, the tail uninitialised memory). DDS itself sends the exact length, and
strict readers (rosbags) reject the padded form with "CDR message size
mismatch". :func:`serialize` trims the buffer to the exact CDR (XCDR1, with the
4-byte encapsulation header) length computed from the message's fields by
:func:`cdr_size`.
"""
from rclpy.serialization import serialize_message

_BASIC = {'boolean': 1, 'octet': 1, 'char': 1, 'uint8': 1, 'int8': 1, 'wchar': 2,
          'uint16': 2, 'int16': 2, 'uint32': 4, 'int32': 4, 'float': 4, 'uint64': 8,
          'int64': 8, 'double': 8, 'long double': 16}


def _align(off: int, n: int) -> int:
    return off + (-off % n)


def _elem_size(tdef, value, off: int) -> int:
    """Return the offset after serializing ``value`` of rosidl type ``tdef`` at ``off``."""
    cls = type(tdef).__name__
    if cls == 'BasicType':
        size = _BASIC[tdef.typename]
        return _align(off, min(size, 8)) + size
    if cls in ('UnboundedString', 'BoundedString'):
        data = value.encode('utf-8') if isinstance(value, str) else bytes(value)
        return _align(off, 4) + 4 + len(data) + 1
    if cls in ('UnboundedWString', 'BoundedWString'):
        return _align(off, 4) + 4 + 2 * (len(value) + 1)
    if cls == 'NamespacedType':
        return _struct_end(value, off)
    if cls in ('UnboundedSequence', 'BoundedSequence', 'Array'):
        vt = tdef.value_type
        if cls != 'Array':
            off = _align(off, 4) + 4
        n = len(value)
        if n == 0:
            return off
        if type(vt).__name__ == 'BasicType':
            size = _BASIC[vt.typename]
            return _align(off, min(size, 8)) + n * size
        for item in value:
            off = _elem_size(vt, item, off)
        return off
    raise TypeError(f'cdr_size: unsupported field type {tdef!r}')


def _struct_end(msg, off: int) -> int:
    cls = type(msg)
    types = cls.SLOT_TYPES
    if not types:  # empty message: one structure_needs_at_least_one_member byte
        return off + 1
    for name, tdef in zip(cls.get_fields_and_field_types(), types):
        off = _elem_size(tdef, getattr(msg, name), off)
    return off


def cdr_size(msg) -> int:
    """Return the exact CDR size of an rclpy message in bytes, encapsulation header included."""
    return 4 + _struct_end(msg, 0)


def serialize(msg) -> bytes:
    """Serialize an rclpy message to exactly its CDR bytes (see the module docstring)."""
    raw = serialize_message(msg)
    n = cdr_size(msg)
    return raw[:n] if len(raw) > n else raw
