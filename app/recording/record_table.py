"""``RecordTable``: many messages of one template as complete MCAP message records, column by column.

The per-tick messages have a fixed layout (a template, ``cdr.Template``) with a few numbers that
change. Rather than pack each message on its own, a batch of one template's messages is one numpy
structured array whose rows are whole MCAP message records (record header, then the CDR bytes):
each row starts as the template's bytes and each changing field is filled for all rows at once.

A column goes in only when its values keep their exact value in the field's type (the same rules
as the checking encoder's exact types: floats for a float field, bools for a bool, integers in
range, arrays of the field's dtype and length); otherwise ``block`` returns None and the caller
encodes those messages one by one with the checking encoder. So the bytes are
the checking encoder's (tests/test_recording_messages.py compares them).
"""

from __future__ import annotations

from collections.abc import Sequence
from operator import attrgetter
from typing import Any

import numpy as np

from app.recording.batch_writer import _HEADER_SIZE, LOG_TIME_OFFSET, PUBLISH_TIME_OFFSET, Block, record_header
from app.recording.cdr import Path, Template, field_type

_FLOAT32_MAX = float(np.finfo(np.float32).max)


class RecordTable:
    """Records of ``template``'s messages on ``channel``; ``variable`` are the template's changing
    fields, in the order of the columns ``block`` is given."""

    def __init__(self, channel: int, template: Template, variable: list[Path]) -> None:
        self.channel = channel
        data = template.template
        self.width = _HEADER_SIZE + len(data)
        self._row = np.frombuffer(record_header(channel, len(data)) + data, dtype=np.uint8)
        names, formats, offsets = ["log", "publish"], ["<u8", "<u8"], [LOG_TIME_OFFSET, PUBLISH_TIME_OFFSET]
        self._fields: list[tuple[str, np.dtype, str, int | None, tuple[int, int]]] = []
        for i, path in enumerate(variable):
            offset, ros_type, n = template.leaves[path]
            dtype, kind, limits = field_type(ros_type)
            name = f"v{i}"
            names.append(name)
            formats.append(dtype if n is None else (dtype, (n,)))
            offsets.append(_HEADER_SIZE + offset)
            self._fields.append((name, dtype, kind if ros_type != "float32" else "f4", n, limits))
        self._dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": self.width})

    def block(self, times: np.ndarray, columns: Sequence[Sequence[Any]]) -> Block | None:
        """The records of ``len(times)`` messages (log times ``times``, ns, int64), their fields'
        values in ``columns``; None when a value does not fit its field's fast path (see the module)."""
        n = len(times)
        filled = []
        for (name, dtype, kind, size, limits), column in zip(self._fields, columns, strict=True):
            values = _column(column, dtype, kind, size, limits)
            if values is None or len(values) != n:
                return None
            filled.append((name, values))
        table = np.empty(n, dtype=self._dtype)
        rows = table.view(np.uint8).reshape(n, self.width)
        rows[:] = self._row
        table["log"] = times
        table["publish"] = times
        for name, values in filled:
            table[name] = values
        return Block.of_rows(self.channel, times, rows)


_DTYPE = attrgetter("dtype")


def _column(column: Sequence[Any] | np.ndarray, dtype: np.dtype, kind: str, size: int | None,
            limits: tuple[int, int]) -> np.ndarray | None:
    """``column`` (an array, or a list of values or of arrays) as an array of the field's values,
    or None when a value would not keep its exact value in the field's type."""
    if size is not None:  # arrays: exactly the field's dtype and length
        if isinstance(column, np.ndarray):
            return column if column.dtype == dtype and column.shape[1:] == (size,) else None
        if set(map(type, column)) != {np.ndarray} or set(map(_DTYPE, column)) != {dtype} \
                or set(map(len, column)) != {size}:
            return None
        flat = np.concatenate(column)
        return flat.reshape(len(column), size) if flat.ndim == 1 else None
    if isinstance(column, np.ndarray):
        got = column.dtype.kind
        values = column
    else:  # Python values: exactly bools, floats or integers
        types = set(map(type, column))
        got = "b" if types == {bool} else "f" if types == {float} else "i" if types == {int} else "?"
        values = np.array(column, dtype=np.float64 if got == "f" else np.int64 if got == "i" else bool)
    if values.ndim != 1:
        return None
    if kind == "b":
        return values if got == "b" else None
    if kind in ("f", "f4"):
        if got != "f" or (kind == "f4" and np.any(np.isfinite(values) & (np.abs(values) > _FLOAT32_MAX))):
            return None
        return values
    if got not in "iu":
        return None
    if np.can_cast(values.dtype, dtype, "safe"):  # every value of its type fits
        return values
    if len(values) and (values.min() < limits[0] or values.max() > limits[1]):
        return None
    return values
