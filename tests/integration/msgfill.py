"""Deterministic values for every field of any ROS message type, from its introspection.

Both ends of the round-trip test fill messages with the same seed, so the
receiver can compare field by field, arrays and nested messages included.
"""
import importlib
import inspect

_SCALARS = {"boolean", "octet", "char", "float", "double", "int8", "uint8", "int16",
            "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"}


def _scalar(typ, seed):
    if typ == "boolean":
        return seed % 2 == 1
    if typ in ("float", "double"):
        return seed * 0.25 + 0.125
    if typ in ("string", "wstring"):
        return f"s{seed}"
    if typ in ("octet",):
        return bytes([seed % 256])
    if typ == "char":
        return seed % 128
    return seed % 100 + 1


def _msg_class(typ):
    pkg, name = typ.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _value(typ, seed):
    if typ.startswith("sequence<"):
        inner = typ[len("sequence<"):-1].split(",")[0]
        return [_value(inner, seed + i) for i in range(3)]
    if typ.endswith("]"):
        inner, size = typ[:-1].split("[")
        return [_value(inner, seed + i) for i in range(int(size))]
    if typ in _SCALARS:
        return _scalar(typ, seed)
    if typ == "builtin_interfaces/Time" or typ == "builtin_interfaces/Duration":
        return _msg_class(typ)(sec=seed, nanosec=seed * 1000)
    return fill(_msg_class(typ)(), seed)


def fill(msg, seed=1):
    """Fill every field of ``msg`` with values derived from ``seed``; return msg."""
    for i, (field, typ) in enumerate(msg.get_fields_and_field_types().items()):
        setattr(msg, field, _value(typ, seed * 31 + i))
    return msg


def to_plain(msg):
    """Nested dict/list form of a message, for equality checks and error messages."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: to_plain(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ in ("array", "ndarray"):
        return [to_plain(v) for v in msg]
    if hasattr(msg, "item"):
        return msg.item()
    return msg


def interface_types(package="gaze_interfaces"):
    """(message classes, service classes) of an interface package."""
    msgs = importlib.import_module(f"{package}.msg")
    srvs = importlib.import_module(f"{package}.srv")
    msg_types = [c for _, c in inspect.getmembers(msgs, inspect.isclass)
                 if hasattr(c, "get_fields_and_field_types")]
    srv_types = [c for _, c in inspect.getmembers(srvs, inspect.isclass)
                 if hasattr(c, "Request") and hasattr(c, "Response")]
    return msg_types, srv_types
