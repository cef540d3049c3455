"""A checking CDR encoder for ROS 2 message definitions (``.msg`` text).

Why not only ``mcap_ros2``'s encoder: it fills a missing field with its
default, pads or cuts a fixed array to length and packs element by element
(about 30 µs for one 54-word fingertip frame). A recording must not silently
store zeros for a forgotten field, and it runs once per tick. This encoder
parses the same concatenated schema text the MCAP file carries, refuses a
message with a missing, unknown or mistyped field (naming it), and packs
numeric arrays with numpy. Its bytes are identical to ``mcap_ros2``'s for
valid messages (tests/test_recording_messages.py checks every type), and the
file is read back with ``mcap_ros2.decoder.DecoderFactory``.

Encoding: CDR little-endian with the 4-byte encapsulation header
``00 01 00 00``; every primitive is aligned to its size counted from the end
of that header; strings are a uint32 length (with the NUL) then the bytes
and a NUL; sequences are a uint32 count then the elements.
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

_HEADER = b"\x00\x01\x00\x00"

# ros type -> (struct format, size, numpy dtype, kind) ; kind: i integer, f float, b bool
_PRIMITIVES: dict[str, tuple[str, int, str, str]] = {
    "bool": ("<?", 1, "?", "b"),
    "byte": ("<B", 1, "<u1", "i"),
    "char": ("<b", 1, "<i1", "i"),
    "int8": ("<b", 1, "<i1", "i"),
    "uint8": ("<B", 1, "<u1", "i"),
    "int16": ("<h", 2, "<i2", "i"),
    "uint16": ("<H", 2, "<u2", "i"),
    "int32": ("<i", 4, "<i4", "i"),
    "uint32": ("<I", 4, "<u4", "i"),
    "int64": ("<q", 8, "<i8", "i"),
    "uint64": ("<Q", 8, "<u8", "i"),
    "float32": ("<f", 4, "<f4", "f"),
    "float64": ("<d", 8, "<f8", "f"),
}
_INT_RANGE = {t: (int(np.iinfo(d).min), int(np.iinfo(d).max)) for t, (_, _, d, k) in _PRIMITIVES.items() if k == "i"}
_FIELD = re.compile(r"^(?P<type>[A-Za-z0-9_/]+)(?P<array>\[(?P<size><=)?(?P<n>\d*)\])?\s+(?P<name>[a-z][a-z0-9_]*)\s*$")


class MessageValidationError(ValueError):
    """A message does not match its definition; the text names type and field."""


class _Bad(Exception):
    """Raised inside the encoder; the path to the field is collected on the way out."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason
        self.path: list[str] = []


_BOOL = (bool, np.bool_)
_NUMBER = (int, float, np.integer, np.floating)
_FLOAT = (float, np.floating)
_SEQ = (list, tuple)
_BYTES = (bytes, bytearray, memoryview)


@dataclass(frozen=True)
class FieldSpec:
    name: str
    type: str
    """A primitive, ``string``, or a full nested type name (``pkg/Type``)."""
    array: int | None
    """None: a single value; -1: a sequence; n ≥ 0: a fixed array of n."""


def _short(name: str) -> str:
    """``pkg/msg/Type`` and ``pkg/Type`` both name ``pkg/Type``."""
    parts = name.split("/")
    return f"{parts[0]}/{parts[-1]}" if len(parts) > 1 else name


def parse_definitions(schema_name: str, text: str) -> dict[str, list[FieldSpec]]:
    """Parse a concatenated definition (top type, then ``MSG: pkg/Type`` sections).

    Constants (``type NAME=value``) are skipped: they are not on the wire.
    """
    out: dict[str, list[FieldSpec]] = {}
    current = _short(schema_name)
    package = current.split("/")[0]
    for section in re.split(r"^={3,}\s*$", text, flags=re.MULTILINE):
        fields: list[FieldSpec] = []
        for raw in section.splitlines():
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            if line.startswith("MSG:"):
                current = _short(line[4:].strip())
                package = current.split("/")[0]
                continue
            if "=" in line:
                continue  # a constant
            m = _FIELD.match(line)
            if m is None:
                raise ValueError(f"{current}: cannot parse definition line {raw!r}")
            ftype = m["type"]
            if ftype not in _PRIMITIVES and ftype != "string":
                # ROS 2 rule: ``Header`` alone means std_msgs/Header; other bare names are this package's.
                if ftype == "Header":
                    ftype = "std_msgs/Header"
                ftype = _short(ftype) if "/" in ftype else f"{package}/{ftype}"
            array = None if m["array"] is None else (-1 if (m["n"] == "" or m["size"]) else int(m["n"]))
            fields.append(FieldSpec(m["name"], ftype, array))
        out[current] = fields
    out.setdefault("builtin_interfaces/Time", [FieldSpec("sec", "int32", None), FieldSpec("nanosec", "uint32", None)])
    return out


Encoder = Callable[[Mapping[str, Any]], bytes]


def compile_encoder(schema_name: str, text: str) -> Encoder:
    """An encoder for messages of ``schema_name`` given as nested dicts.

    Numeric arrays may be numpy arrays, lists or tuples; ``uint8[]`` may be
    bytes. Raises MessageValidationError naming ``Type.field`` on a missing
    or unknown field, a value of the wrong type, an integer out of range or
    a fixed array of the wrong length.
    """
    defs = parse_definitions(schema_name, text)
    top = _short(schema_name)
    if top not in defs:
        raise ValueError(f"{schema_name}: no definition found")
    writers: dict[str, Callable[[bytearray, Any], None]] = {}

    def struct_writer(type_name: str) -> Callable[[bytearray, Any], None]:
        if type_name in writers:
            return writers[type_name]
        if type_name not in defs:
            raise ValueError(f"{schema_name}: the nested type {type_name} is not defined in the schema text")
        ops = [(f.name, _field_writer(f, struct_writer, type_name)) for f in defs[type_name]]
        names = frozenset(f.name for f in defs[type_name])
        short = type_name.split("/")[-1]

        def write(buf: bytearray, msg: Any) -> None:
            if not isinstance(msg, Mapping):
                raise _Bad(f"expected a {short} mapping, got {type(msg).__name__}")
            if len(msg) != len(names) or not names.issuperset(msg):
                _report_keys(msg, names)
            for name, op in ops:
                try:
                    op(buf, msg[name])
                except _Bad as bad:
                    bad.path.insert(0, name)
                    raise

        writers[type_name] = write
        return write

    top_writer = struct_writer(top)
    label = top.split("/")[-1]

    def encode(msg: Mapping[str, Any]) -> bytes:
        buf = bytearray(_HEADER)
        try:
            top_writer(buf, msg)
        except _Bad as bad:
            where = ".".join([label, *bad.path]).replace(".[", "[")
            raise MessageValidationError(f"{where}: {bad.reason}") from None
        return bytes(buf)

    return encode


def _report_keys(msg: Mapping[str, Any], names: frozenset[str]) -> None:
    missing = sorted(names - set(msg))
    unknown = sorted(set(msg) - names)
    parts = []
    if missing:
        parts.append(f"missing field(s) {', '.join(missing)}")
    if unknown:
        parts.append(f"unknown field(s) {', '.join(map(str, unknown))}")
    raise _Bad("; ".join(parts))


def _pad(buf: bytearray, size: int) -> None:
    rem = (len(buf) - 4) % size
    if rem:
        buf.extend(b"\0" * (size - rem))


def _field_writer(f: FieldSpec, struct_writer: Callable[[str], Callable], owner: str) -> Callable:
    if f.type == "string":
        return _string_writer if f.array is None else _array_of(_string_writer, f.array)
    if f.type in _PRIMITIVES:
        return _scalar_writer(f.type) if f.array is None else _numeric_array_writer(f.type, f.array)
    nested = None

    def nested_write(buf: bytearray, value: Any) -> None:
        nonlocal nested
        if nested is None:
            nested = struct_writer(f.type)
        nested(buf, value)

    return nested_write if f.array is None else _array_of(nested_write, f.array)


_PACK_U32 = struct.Struct("<I").pack
_ZEROS = (b"", b"\0", b"\0\0", b"\0\0\0")


def _string_writer(buf: bytearray, value: Any) -> None:
    if not isinstance(value, str):
        raise _Bad(f"expected a string, got {type(value).__name__}")
    data = value.encode("utf-8")
    buf += _ZEROS[-(len(buf) - 4) & 3]  # the length is aligned to 4 (``_pad``, inline: strings are many)
    buf += _PACK_U32(len(data) + 1)
    buf += data
    buf.append(0)


def _array_of(item: Callable, size: int) -> Callable:
    def write(buf: bytearray, value: Any) -> None:
        if not isinstance(value, _SEQ):
            raise _Bad(f"expected a list, got {type(value).__name__}")
        if size >= 0 and len(value) != size:
            raise _Bad(f"expected exactly {size} items, got {len(value)}")
        if size < 0:
            _pad(buf, 4)
            buf += struct.pack("<I", len(value))
        for i, v in enumerate(value):
            try:
                item(buf, v)
            except _Bad as bad:
                bad.path.insert(0, f"[{i}]")
                raise

    return write


def _scalar_writer(ros_type: str) -> Callable:
    fmt, size, _, kind = _PRIMITIVES[ros_type]
    packer = struct.Struct(fmt).pack
    lo, hi = _INT_RANGE.get(ros_type, (0, 0))

    def write(buf: bytearray, value: Any) -> None:
        if kind == "b":
            if not isinstance(value, _BOOL):
                raise _Bad(f"expected a bool, got {type(value).__name__}")
            buf.append(1 if value else 0)
            return
        if isinstance(value, _BOOL) or not isinstance(value, _NUMBER):
            raise _Bad(f"expected a {ros_type} number, got {type(value).__name__}")
        if kind == "i":
            if isinstance(value, _FLOAT) and not float(value).is_integer():
                raise _Bad(f"expected an integer ({ros_type}), got {value!r}")
            value = int(value)
            if not lo <= value <= hi:
                raise _Bad(f"{value} is out of range for {ros_type}")
        elif ros_type == "float32" and math.isfinite(value) and abs(value) > 3.4028234663852886e38:
            raise _Bad(f"{value} does not fit a float32")
        if size > 1:
            _pad(buf, size)
        buf += packer(value)

    return write


def _numeric_array_writer(ros_type: str, size: int) -> Callable:
    _, item_size, dtype, kind = _PRIMITIVES[ros_type]
    lo, hi = _INT_RANGE.get(ros_type, (0, 0))
    target = np.dtype(dtype)

    def write(buf: bytearray, value: Any) -> None:
        if isinstance(value, _BYTES) and item_size == 1 and kind == "i":
            data = bytes(value)
            n = len(data)
        else:
            arr = value if isinstance(value, np.ndarray) else _as_array(value)
            if arr.ndim != 1:
                raise _Bad(f"expected a 1-D array, got shape {arr.shape}")
            n = len(arr)
            if arr.dtype != target:
                arr = _convert(arr, ros_type, kind, target, lo, hi)
            data = arr.tobytes()
        if size >= 0 and n != size:
            raise _Bad(f"expected exactly {size} items, got {n}")
        if size < 0:
            _pad(buf, 4)
            buf += struct.pack("<I", n)
        if n and item_size > 1:
            _pad(buf, item_size)
        buf += data

    return write


def _as_array(value: Any) -> np.ndarray:
    if not isinstance(value, _SEQ):
        raise _Bad(f"expected an array, got {type(value).__name__}")
    try:
        arr = np.asarray(value)
    except ValueError as exc:
        raise _Bad(f"not a flat numeric array ({exc})") from None
    if len(value) == 0:
        return np.zeros(0)
    return arr


def _convert(arr: np.ndarray, ros_type: str, kind: str, target: np.dtype, lo: int, hi: int) -> np.ndarray:
    k = arr.dtype.kind
    if kind == "b":
        if k != "b" and len(arr):
            raise _Bad(f"expected bools for {ros_type}[], got {arr.dtype}")
        return arr.astype(target)
    if k not in "biuf" and len(arr):
        raise _Bad(f"expected numbers for {ros_type}[], got {arr.dtype}")
    if kind == "i" and len(arr):
        if k == "b":
            raise _Bad(f"expected integers for {ros_type}[], got bools")
        if k == "f" and not np.all(np.isfinite(arr) & (arr == np.round(arr))):
            raise _Bad(f"expected integers for {ros_type}[], got non-integral values")
        if arr.min() < lo or arr.max() > hi:
            raise _Bad(f"values out of range for {ros_type} ({arr.min()}..{arr.max()})")
    elif kind == "f" and k == "b" and len(arr):
        raise _Bad(f"expected numbers for {ros_type}[], got bools")
    return arr.astype(target)


Path = tuple[str | int, ...]


def field_type(ros_type: str) -> tuple[np.dtype, str, tuple[int, int]]:
    """A primitive's numpy dtype (little-endian), kind (i integer, f float, b bool) and, for an
    integer, its range (for callers that fill many messages at once)."""
    _, _, dtype, kind = _PRIMITIVES[ros_type]
    return np.dtype(dtype), kind, _INT_RANGE.get(ros_type, (0, 0))


class Template:
    """The layout of messages that differ from a prototype only in some numbers.

    The prototype is encoded (and so validated) once by the checking encoder; ``template`` holds
    its bytes and ``leaves`` where each numeric field lies, so that a caller fills the
    ``variable`` fields of many messages at once (``record_table.RecordTable``). Strings and
    array lengths are part of the template: a message with other strings needs another one.
    """

    def __init__(self, schema_name: str, text: str, prototype: Mapping[str, Any], variable: list[Path]) -> None:
        full = compile_encoder(schema_name, text)(prototype)
        defs = parse_definitions(schema_name, text)
        buf = bytearray(_HEADER)
        leaves: dict[Path, tuple[int, str, int | None]] = {}
        _trace(defs, _short(schema_name), prototype, buf, (), leaves)
        if bytes(buf) != full:
            raise AssertionError(f"{schema_name}: template layout disagrees with the encoder")  # a bug here
        self.template = full
        self.leaves = leaves
        """Where each numeric field of the prototype lies: path -> (byte offset from the start of the
        message, ROS type, array length or None)."""
        for path in variable:
            if path not in leaves:
                raise ValueError(f"{schema_name}: {'.'.join(map(str, path))} is not a numeric field")


def _trace(defs: dict[str, list[FieldSpec]], type_name: str, msg: Mapping[str, Any], buf: bytearray,
           path: Path, leaves: dict[Path, tuple[int, str, int | None]]) -> None:
    """Encode like the checking encoder (already run) while noting where each numeric leaf lands."""
    for f in defs[type_name]:
        value, here = msg[f.name], (*path, f.name)
        if f.type == "string":
            items = [value] if f.array is None else list(value)
            if f.array is not None and f.array < 0:
                _pad(buf, 4)
                buf += struct.pack("<I", len(items))
            for s in items:
                _string_writer(buf, s)
        elif f.type in _PRIMITIVES:
            fmt, size, dtype, _ = _PRIMITIVES[f.type]
            if f.array is None:
                if size > 1:
                    _pad(buf, size)
                leaves[here] = (len(buf), f.type, None)
                buf += struct.pack(fmt, value)
            else:
                data = bytes(value) if isinstance(value, _BYTES) else np.asarray(value).astype(dtype).tobytes()
                n = len(data) // size
                if f.array < 0:
                    _pad(buf, 4)
                    buf += struct.pack("<I", n)
                if n and size > 1:
                    _pad(buf, size)
                leaves[here] = (len(buf), f.type, n)
                buf += data
        elif f.array is None:
            _trace(defs, f.type, value, buf, here, leaves)
        else:
            if f.array < 0:
                _pad(buf, 4)
                buf += struct.pack("<I", len(value))
            for i, item in enumerate(value):
                _trace(defs, f.type, item, buf, (*here, i), leaves)
