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


# Per message class: a plan of field operations, and whether every field has a
# fixed size (then the size only depends on the start offset modulo 8: cached).
_PLANS = {}
_FIXED_ENDS = {}
_BASIC_OP, _STR_OP, _WSTR_OP, _STRUCT_OP, _SEQ_OP, _ARR_OP = range(6)


def _op(name: str, tdef):
    cls = type(tdef).__name__
    if cls == 'BasicType':
        size = _BASIC[tdef.typename]
        return (_BASIC_OP, name, size, min(size, 8)), True
    if cls in ('UnboundedString', 'BoundedString'):
        return (_STR_OP, name), False
    if cls in ('UnboundedWString', 'BoundedWString'):
        return (_WSTR_OP, name), False
    if cls == 'NamespacedType':
        return (_STRUCT_OP, name), None  # fixed iff the nested class is
    if cls in ('UnboundedSequence', 'BoundedSequence', 'Array'):
        vt = tdef.value_type
        basic = type(vt).__name__ == 'BasicType'
        elem = (_BASIC[vt.typename], min(_BASIC[vt.typename], 8)) if basic else vt
        if cls == 'Array':
            return (_ARR_OP, name, basic, elem), None if not basic else True
        return (_SEQ_OP, name, basic, elem), False
    raise TypeError(f'cdr_size: unsupported field type {tdef!r}')


def _plan(cls):
    plan = _PLANS.get(cls)
    if plan is None:
        ops, fixed = [], True
        for name, tdef in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES):
            op, f = _op(name, tdef)
            ops.append(op)
            if f is False:
                fixed = False
            elif f is None:
                fixed = None if fixed else fixed  # decided from the first message
        plan = _PLANS[cls] = (ops, fixed)
    return plan


def _item_end(item, basic, elem, off: int) -> int:
    if basic:
        return _align(off, elem[1]) + elem[0]
    cls = type(elem).__name__
    if cls in ('UnboundedString', 'BoundedString'):
        data = item.encode('utf-8') if isinstance(item, str) else bytes(item)
        return _align(off, 4) + 4 + len(data) + 1
    if cls in ('UnboundedWString', 'BoundedWString'):
        return _align(off, 4) + 4 + 2 * (len(item) + 1)
    return _struct_end(item, off)


def _walk(msg, ops, off: int) -> int:
    for op in ops:
        kind = op[0]
        if kind == _BASIC_OP:
            off = _align(off, op[3]) + op[2]
            continue
        value = getattr(msg, op[1])
        if kind == _STR_OP:
            off = _align(off, 4) + 5 + len(value.encode('utf-8'))
        elif kind == _STRUCT_OP:
            off = _struct_end(value, off)
        elif kind == _WSTR_OP:
            off = _align(off, 4) + 4 + 2 * (len(value) + 1)
        else:
            _, _, basic, elem = op
            if kind == _SEQ_OP:
                off = _align(off, 4) + 4
            n = len(value)
            if n == 0:
                continue
            if basic:
                off = _align(off, elem[1]) + n * elem[0]
            else:
                for item in value:
                    off = _item_end(item, basic, elem, off)
    return off


def _is_fixed(msg) -> bool:
    """True if every field of ``msg``'s type (recursively) has a fixed size."""
    cls = type(msg)
    ops, fixed = _plan(cls)
    if fixed is None:
        fixed = True
        for op in ops:
            if op[0] == _STRUCT_OP:
                fixed = _is_fixed(getattr(msg, op[1]))
            elif op[0] == _ARR_OP and not op[2]:
                value = getattr(msg, op[1])
                fixed = all(not isinstance(v, (str, bytes)) and _is_fixed(v) for v in value)
            elif op[0] in (_STR_OP, _WSTR_OP, _SEQ_OP):
                fixed = False
            if not fixed:
                break
        _PLANS[cls] = (ops, fixed)
    return fixed


def _struct_end(msg, off: int) -> int:
    cls = type(msg)
    ops, _ = _plan(cls)
    if not ops:  # empty message: one structure_needs_at_least_one_member byte
        return off + 1
    if _is_fixed(msg):
        key = (cls, off & 7)
        delta = _FIXED_ENDS.get(key)
        if delta is None:
            delta = _FIXED_ENDS[key] = _walk(msg, ops, off & 7) - (off & 7)
        return off + delta
    return _walk(msg, ops, off)


def cdr_size(msg) -> int:
    """Return the exact CDR size of an rclpy message in bytes, encapsulation header included."""
    return 4 + _struct_end(msg, 0)


def serialize(msg) -> bytes:
    """Serialize an rclpy message to exactly its CDR bytes (see the module docstring)."""
    raw = serialize_message(msg)
    n = cdr_size(msg)
    return raw[:n] if len(raw) > n else raw
