"""Interface type names, message <-> plain data, YAML: the pure half of ``ros2lite``.

ros2cli's helpers (``rosidl_runtime_py``) are not on PyPI, so this module does
what ``ros2 topic echo/pub`` and ``ros2 service call`` need from them, using only
what every generated Python message offers: ``get_fields_and_field_types()``
and its attributes. Nothing here creates a node or starts DDS; the generated
message modules are imported with ``importlib`` on demand.

- :func:`parse_type_name` / :func:`import_interface`: 'pkg/msg/Name', 'pkg/Name'
  (resolved to msg, srv or action like ros2 does) to the Python class.
- :func:`message_to_dict`: a message to nested dicts/lists of plain Python
  values (YAML-friendly), optionally truncating long arrays and strings like
  ``ros2 topic echo``.
- :func:`dict_to_message` / :func:`fill_message`: plain data (parsed YAML) to a
  message, field by field, with :class:`ConversionError` naming the field path
  on unknown fields, wrong types, out-of-range integers and wrong array sizes.
- :func:`load_yaml` / :func:`dump_yaml`.
- :func:`find_interface_file` / :func:`interface_definition`: the ``.msg`` /
  ``.srv`` text of a type with nested types expanded (``ros2 interface show``).
"""
import array
import difflib
import importlib
import math
import os
import re
from functools import lru_cache

import yaml

KINDS = ("msg", "srv", "action")
DEFAULT_TRUNCATE_LENGTH = 128   # ros2 topic echo's default

_INT_RANGES = {
    "int8": (-2 ** 7, 2 ** 7 - 1), "uint8": (0, 2 ** 8 - 1),
    "int16": (-2 ** 15, 2 ** 15 - 1), "uint16": (0, 2 ** 16 - 1),
    "int32": (-2 ** 31, 2 ** 31 - 1), "uint32": (0, 2 ** 32 - 1),
    "int64": (-2 ** 63, 2 ** 63 - 1), "uint64": (0, 2 ** 64 - 1),
    "char": (0, 255),
}
_FLOATS = {"float", "double", "long double"}
_STRINGS = {"string", "wstring"}
_BASIC = set(_INT_RANGES) | _FLOATS | _STRINGS | {"boolean", "octet"}
_TIME_TYPES = {"builtin_interfaces/Time", "builtin_interfaces/Duration"}


class InterfaceError(LookupError):
    """A type name that is malformed or names no importable message/service."""


class ConversionError(ValueError):
    """Data that does not fit a message: the text names the field path."""


# ---------------------------------------------------------------- type names

_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def parse_type_name(name, default_kind="msg"):
    """Split 'pkg/msg/Name', 'pkg/Name' or 'pkg.msg.Name' into (pkg, kind, Name).

    With two parts the kind is ``default_kind`` (``None``: not decided, the
    caller tries msg, srv, action in that order).
    """
    text = str(name).strip()
    parts = text.replace(".", "/").split("/") if "/" not in text else text.split("/")
    if len(parts) == 2:
        pkg, kind, base = parts[0], default_kind, parts[1]
    elif len(parts) == 3:
        pkg, kind, base = parts
        if kind not in KINDS:
            raise InterfaceError(
                f"bad type name '{name}': the middle part must be one of {', '.join(KINDS)}")
    else:
        raise InterfaceError(
            f"bad type name '{name}': expected 'package/msg/Name' or 'package/Name'")
    if not (_NAME_RE.match(pkg) and _NAME_RE.match(base)):
        raise InterfaceError(f"bad type name '{name}'")
    return pkg, kind, base


def _is_interface_class(obj, kind):
    if kind == "msg":
        return hasattr(obj, "get_fields_and_field_types")
    if kind == "srv":
        return hasattr(obj, "Request") and hasattr(obj, "Response")
    return hasattr(obj, "Goal") and hasattr(obj, "Result")


def _try_import(pkg, kind, base):
    """(class or None, error text or None)."""
    try:
        module = importlib.import_module(f"{pkg}.{kind}")
    except ModuleNotFoundError as err:
        if err.name in (pkg, f"{pkg}.{kind}"):
            return None, f"package '{pkg}' has no {kind} interfaces (no module {pkg}.{kind})"
        raise
    cls = getattr(module, base, None)
    # A srv module also holds messages: Name_Request, Name_Response, Name_Event.
    if cls is not None and (_is_interface_class(cls, kind) or _is_interface_class(cls, "msg")):
        return cls, None
    names = sorted(n for n in dir(module) if not n.startswith("_")
                   and _is_interface_class(getattr(module, n), kind))
    close = difflib.get_close_matches(base, names, n=3)
    hint = f"; did you mean {', '.join(f'{pkg}/{kind}/{c}' for c in close)}?" if close else ""
    return None, f"package '{pkg}' has no {kind} '{base}'{hint}"


def import_interface(name, kind="msg"):
    """The Python class of a message (``kind='msg'``), service or action type.

    ``kind=None`` accepts whatever the name resolves to, trying msg, srv, then
    action for a two-part name. A service's own request/response types are
    messages too: 'pkg/srv/Name_Request' imports with ``kind='msg'``.
    Raises :class:`InterfaceError` with a readable reason.
    """
    pkg, name_kind, base = parse_type_name(name, default_kind=None)
    if name_kind is not None:
        candidates = [name_kind]
    elif kind is not None:
        candidates = [kind]
    else:
        candidates = list(KINDS)
    errors = []
    for cand in candidates:
        cls, err = _try_import(pkg, cand, base)
        if cls is not None:
            if kind == "msg" and cand != "msg" and not _is_interface_class(cls, "msg"):
                raise InterfaceError(f"'{name}' is a {cand} type, not a message type")
            if kind in ("srv", "action") and not _is_interface_class(cls, kind):
                raise InterfaceError(f"'{name}' is a message type, not a {kind} type")
            return cls
        errors.append(err)
    raise InterfaceError(f"type '{name}' not found: " + "; ".join(errors))


def type_name_of(cls):
    """'pkg/kind/Name' of a generated class (the form the ROS graph reports)."""
    cls = cls if isinstance(cls, type) else type(cls)
    parts = cls.__module__.split(".")
    return f"{parts[0]}/{parts[1]}/{cls.__name__}"


# ------------------------------------------------------------ field types

class FieldType:
    """One entry of get_fields_and_field_types(): base type and container shape."""

    __slots__ = ("text", "base", "container", "size", "string_bound")

    def __init__(self, text, base, container=None, size=None, string_bound=None):
        self.text = text
        self.base = base            # basic name ('double', 'string') or 'pkg/Name'
        self.container = container  # None, 'array' (fixed size) or 'sequence'
        self.size = size            # array length, or sequence bound (None: unbounded)
        self.string_bound = string_bound

    @property
    def is_basic(self):
        return self.base in _BASIC

    def __repr__(self):
        return f"FieldType({self.text!r})"


@lru_cache(maxsize=None)
def parse_field_type(text):
    """Parse a type string like 'double[4]', 'sequence<uint8, 10>', 'string<5>'."""
    container = size = None
    inner = text.strip()
    m = re.match(r"^sequence<(.+?)(?:,\s*(\d+))?>$", inner)
    if m:
        container, inner = "sequence", m.group(1).strip()
        size = int(m.group(2)) if m.group(2) else None
    else:
        m = re.match(r"^(.+)\[(\d+)\]$", inner)
        if m:
            container, inner, size = "array", m.group(1).strip(), int(m.group(2))
    string_bound = None
    m = re.match(r"^(w?string)<(\d+)>$", inner)
    if m:
        inner, string_bound = m.group(1), int(m.group(2))
    if inner not in _BASIC and "/" not in inner:
        raise InterfaceError(f"unsupported field type '{text}'")
    return FieldType(text, inner, container, size, string_bound)


def fields_of(msg_or_cls):
    """Ordered {field name: FieldType} of a message class or instance."""
    return {name: parse_field_type(typ)
            for name, typ in msg_or_cls.get_fields_and_field_types().items()}


@lru_cache(maxsize=None)
def _message_class(base):
    pkg, name = base.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


# ----------------------------------------------------------- msg -> dict

def _plain(value, truncate_length):
    if hasattr(value, "get_fields_and_field_types"):
        return message_to_dict(value, truncate_length)
    if isinstance(value, bytes):
        return value[0] if len(value) == 1 else list(value)
    if isinstance(value, str):
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + "..."
        return value
    if isinstance(value, bool):
        return bool(value)
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return float(value)
    if value is None:
        return value
    if hasattr(value, "tolist"):          # numpy arrays and numpy scalars
        value = value.tolist()
        if not isinstance(value, list):
            return value
    if isinstance(value, (list, tuple, array.array)):
        items = value
        cut = truncate_length is not None and len(items) > truncate_length
        if cut:
            items = items[:truncate_length]
        if isinstance(items, array.array):
            out = items.tolist()
        else:
            out = [_plain(v, truncate_length) for v in items]
        if cut:
            out.append("...")
        return out
    if hasattr(value, "item"):
        return value.item()
    return value


def message_to_dict(msg, truncate_length=None, no_arr=False, no_str=False):
    """Nested dict (field order kept) of plain Python values: ints, floats, bools,
    strings, lists. Octets become ints. ``truncate_length``: keep at most that many
    elements of arrays/characters of strings, marking the cut with '...' (as
    ``ros2 topic echo`` does); ``None`` keeps everything. ``no_arr`` / ``no_str``
    leave array / string fields out of the top level and nested messages."""
    out = {}
    for name, ftype in fields_of(msg).items():
        if no_arr and ftype.container is not None:
            continue
        if no_str and ftype.container is None and ftype.base in _STRINGS:
            continue
        value = getattr(msg, name)
        if hasattr(value, "get_fields_and_field_types"):
            out[name] = message_to_dict(value, truncate_length, no_arr, no_str)
        else:
            out[name] = _plain(value, truncate_length)
    return out


# ----------------------------------------------------------- dict -> msg

def _where(path):
    return f"field '{path}'" if path else "the message"


def _describe(value):
    return f"{type(value).__name__} {value!r}" if not isinstance(value, str) else f"string {value!r}"


def _convert_basic(base, value, path, string_bound=None):
    """One basic value, checked and converted to what the generated setter accepts."""
    if value is None:
        raise ConversionError(f"{_where(path)} ({base}): null is not a value")
    if base == "boolean":
        if isinstance(value, bool):
            return value
        raise ConversionError(f"{_where(path)} (boolean): expected true or false, got "
                              f"{_describe(value)}")
    if base in _FLOATS:
        if isinstance(value, bool):
            raise ConversionError(f"{_where(path)} ({base}): expected a number, got a bool")
        if isinstance(value, (int, float)):
            return float(value)
        if hasattr(value, "dtype") and value.dtype.kind in "fiu":
            return float(value)
        if isinstance(value, str):
            # YAML 1.1 reads 1e-3 (no dot) and 'inf' as strings: take any number spelling.
            try:
                return float(value)
            except ValueError:
                pass
        raise ConversionError(f"{_where(path)} ({base}): expected a number, got "
                              f"{_describe(value)}")
    if base in _INT_RANGES:
        if hasattr(value, "dtype") and value.dtype.kind in "iu":
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise ConversionError(f"{_where(path)} ({base}): expected an integer, got "
                                      f"{_describe(value)}")
        lo, hi = _INT_RANGES[base]
        if not lo <= value <= hi:
            raise ConversionError(
                f"{_where(path)} ({base}): {value} is out of range [{lo}, {hi}]")
        return value
    if base == "octet":
        if isinstance(value, bytes) and len(value) == 1:
            return value
        if isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= 255:
            return bytes([value])
        raise ConversionError(f"{_where(path)} (octet): expected an integer 0-255, got "
                              f"{_describe(value)}")
    # string / wstring
    if not isinstance(value, str):
        raise ConversionError(
            f"{_where(path)} ({base}): expected a string, got {_describe(value)} "
            "(quote it in YAML: '...')")
    if string_bound is not None and len(value) > string_bound:
        raise ConversionError(
            f"{_where(path)} ({base}<={string_bound}): {len(value)} characters is too long")
    return value


def _convert_time(cls, value, path, now):
    """builtin_interfaces Time/Duration from {sec, nanosec}, seconds, or 'now'."""
    if isinstance(value, str) and value == "now" and cls.__name__ == "Time":
        if now is None:
            raise ConversionError(f"{_where(path)}: 'now' is not available here")
        sec, nanosec = now()
        return cls(sec=int(sec), nanosec=int(nanosec))
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise ConversionError(f"{_where(path)}: {value} is not a finite time")
        total = int(round(value * 1e9))
        sec, nanosec = divmod(total, 1_000_000_000)
        lo, hi = _INT_RANGES["int32"]
        if not lo <= sec <= hi:
            raise ConversionError(f"{_where(path)}: {value} s is out of range")
        return cls(sec=sec, nanosec=nanosec)
    return None


def _convert_message(base, value, path, now):
    cls = _message_class(base)
    if isinstance(value, cls):
        return value
    if base in _TIME_TYPES:
        converted = _convert_time(cls, value, path, now)
        if converted is not None:
            return converted
    if base == "std_msgs/Header" and value == "auto":
        value = {"stamp": "now"}
    if not isinstance(value, dict):
        hint = " (or seconds, or 'now')" if base in _TIME_TYPES else ""
        raise ConversionError(
            f"{_where(path)} ({base}): expected a mapping of its fields{hint}, got "
            f"{_describe(value)}")
    return fill_message(cls(), value, path, now)


def _convert_value(ftype, value, path, now):
    if ftype.container is None:
        if ftype.is_basic:
            return _convert_basic(ftype.base, value, path, ftype.string_bound)
        return _convert_message(ftype.base, value, path, now)
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        value = value.tolist()
    if isinstance(value, bytes) and ftype.base in ("octet", "uint8", "char"):
        value = list(value)
    if isinstance(value, array.array):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise ConversionError(f"{_where(path)} ({ftype.text}): expected a list, got "
                              f"{_describe(value)}")
    n = len(value)
    if ftype.container == "array" and n != ftype.size:
        raise ConversionError(
            f"{_where(path)} ({ftype.text}): needs exactly {ftype.size} values, got {n}")
    if ftype.container == "sequence" and ftype.size is not None and n > ftype.size:
        raise ConversionError(
            f"{_where(path)} ({ftype.text}): at most {ftype.size} values, got {n}")
    if ftype.is_basic:
        return [_convert_basic(ftype.base, v, f"{path}[{i}]", ftype.string_bound)
                for i, v in enumerate(value)]
    return [_convert_message(ftype.base, v, f"{path}[{i}]", now) for i, v in enumerate(value)]


def fill_message(msg, values, path="", now=None):
    """Set the fields named in ``values`` (a dict) on ``msg``; others keep defaults.

    Accepted spellings beyond the plain ones: numbers for float fields may be
    ints or number strings ('1e-3', 'inf'); builtin_interfaces/Time and Duration
    take {sec, nanosec}, a number of seconds, or (Time) 'now' when ``now`` (a
    callable returning (sec, nanosec)) is given; std_msgs/Header takes 'auto'
    (stamp now). Lists, tuples, numpy arrays and array.array all fill arrays.
    Raises :class:`ConversionError` naming the field path. Returns ``msg``.
    """
    if values is None:
        return msg
    if not isinstance(values, dict):
        raise ConversionError(
            f"{_where(path)} ({type_name_of(msg)}): expected a mapping of field names to "
            f"values, got {_describe(values)}")
    fields = fields_of(msg)
    for key, value in values.items():
        sub = f"{path}.{key}" if path else str(key)
        if key not in fields:
            close = difflib.get_close_matches(str(key), list(fields), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise ConversionError(
                f"unknown field '{sub}' in {type_name_of(msg)}{hint} "
                f"(fields: {', '.join(fields) or 'none'})")
        converted = _convert_value(fields[key], value, sub, now)
        try:
            setattr(msg, key, converted)
        except (AssertionError, TypeError, ValueError) as err:
            detail = str(err) or "rejected by the message class"
            raise ConversionError(f"{_where(sub)} ({fields[key].text}): {detail}") from None
    return msg


def dict_to_message(cls, values, now=None):
    """A new ``cls`` message filled from ``values`` (see :func:`fill_message`)."""
    return fill_message(cls(), values, "", now)


# ------------------------------------------------------------------- YAML

def load_yaml(text):
    """Parse command-line YAML ('{a: 1, b: [2, 3]}'); empty text is {}."""
    if text is None or not str(text).strip():
        return {}
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConversionError(f"bad YAML: {' '.join(str(err).split())}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConversionError(
            f"bad YAML: expected a mapping like '{{field: value}}', got {_describe(data)}")
    return data


def dump_yaml(data, flow_style=False):
    """YAML text of plain data (from :func:`message_to_dict`), field order kept."""
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=flow_style,
                          allow_unicode=True, width=10 ** 9)


# --------------------------------------------------- interface definitions

_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
               "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"}


def _prefixes(prefixes=None):
    if prefixes is not None:
        return list(prefixes)
    return [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]


def find_interface_file(name, prefixes=None):
    """(path, pkg, kind, Name) of the .msg/.srv/.action file of a type name.

    Looks in ``<prefix>/share/<pkg>/<kind>/`` of every AMENT_PREFIX_PATH entry;
    a two-part name tries msg, srv, action. Raises :class:`InterfaceError`.
    """
    pkg, kind, base = parse_type_name(name, default_kind=None)
    kinds = [kind] if kind else list(KINDS)
    roots = _prefixes(prefixes)
    for prefix in roots:
        for cand in kinds:
            path = os.path.join(prefix, "share", pkg, cand, f"{base}.{cand}")
            if os.path.isfile(path):
                return path, pkg, cand, base
    if not any(os.path.isdir(os.path.join(p, "share", pkg)) for p in roots):
        raise InterfaceError(f"type '{name}' not found: no package '{pkg}' in "
                             "AMENT_PREFIX_PATH")
    raise InterfaceError(f"type '{name}' not found in package '{pkg}'")


def _field_type_of_line(line):
    """The type token of a definition line, or None for blank/comment/separator lines."""
    code = line.split("#", 1)[0].strip()
    if not code or code == "---":
        return None
    return code.split()[0]


def _nested_name(type_token, pkg):
    """'pkg/Name' for a non-primitive type token, None for a primitive."""
    base = re.sub(r"\[.*\]$", "", type_token)
    base = re.sub(r"<=\d+$", "", base)
    if base in _PRIMITIVES:
        return None
    if "/" in base:
        return base
    if base == "Header":
        return "std_msgs/Header"
    return f"{pkg}/{base}"


def interface_definition(name, comments="top", prefixes=None):
    """Text of a type's definition with nested types expanded and tab-indented.

    ``comments``: 'top' keeps the comments of the named type only (ros2's
    default), 'all' keeps nested ones too, 'none' drops every comment.
    """
    path, pkg, _, _ = find_interface_file(name, prefixes)
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    out = []
    _expand(text, pkg, 0, comments, prefixes, out, ())
    return "\n".join(out)


def _strip_comment(line):
    if "#" not in line:
        return line.rstrip()
    return line.split("#", 1)[0].rstrip()


def _expand(text, pkg, depth, comments, prefixes, out, stack):
    keep = comments == "all" or (comments == "top" and depth == 0)
    indent = "\t" * depth
    for raw in text.splitlines():
        line = raw.rstrip()
        if not keep:
            line = _strip_comment(line)
            if not line.strip():
                continue
        out.append(indent + line if line else line)
        token = _field_type_of_line(raw)
        if token is None:
            continue
        nested = _nested_name(token, pkg)
        if nested is None or nested in stack:
            continue
        try:
            path, npkg, _, _ = find_interface_file(nested.replace("/", "/msg/", 1), prefixes)
        except InterfaceError:
            out.append(indent + "\t# (definition not found)")
            continue
        with open(path, encoding="utf-8") as fh:
            _expand(fh.read(), npkg, depth + 1, comments, prefixes, out, stack + (nested,))
