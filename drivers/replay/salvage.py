"""A recording's records read past damage: each chunk opened on its own, and the chunks after damaged
bytes found again through the file's summary.

A file whose bytes were damaged after it was written (a bad disk, a bad copy) loses only the chunks
that are damaged. A chunk whose CRC does not check, or whose bytes do not decompress, is skipped and
the next one read. When the damage is in the records' framing, so that the file cannot be followed
from one record to the next, the chunks after it are read where the summary's chunk index says they
start. A file cut short (a killed writer) has no summary: its read ends at the cut, as before.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from typing import IO, Any

import zstandard
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Chunk, Footer, McapRecord
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.summary import Summary

CUT_ERRORS = (McapError, EOFError, struct.error, zlib.error, zstandard.ZstdError, ValueError, IndexError)
"""What a torn record at the end of a killed writer's file raises while it is read."""

DAMAGE_ERRORS = (*CUT_ERRORS, RuntimeError)
"""What a damaged chunk raises as it is opened: its CRC does not check (McapError), or its
compressed bytes do not decompress (lz4 raises RuntimeError)."""


def summary_of(f: IO[bytes]) -> Summary | None:
    """``f``'s summary section, or None when it has none or it does not read; ``f`` is left at its start."""
    try:
        summary = SeekingReader(f).get_summary()
    except (*DAMAGE_ERRORS, OSError):
        summary = None
    f.seek(0)
    return summary


def records(f: IO[bytes], summary: Summary | None, damaged: list[str]) -> Iterator[McapRecord]:
    """Every record of ``f`` (at its start) in file order, chunks opened. What could not be read is
    described in ``damaged`` and skipped. Raises what a cut file raises when there is no summary to
    find the rest by."""
    end = 0  # where the last record read whole ends
    try:
        for record in StreamReader(f, validate_crcs=True, emit_chunks=True).records:
            yield from _opened(record, damaged)
            end = f.tell()
    except CUT_ERRORS as exc:
        if summary is None:
            raise
        if end < _data_end(summary, f):  # not just the data section's CRC, failed by a damaged chunk
            damaged.append(f"the records from byte {end} on: {_why(exc)}")
        yield from _indexed_after(f, summary, end, damaged)


def _opened(record: McapRecord, damaged: list[str]) -> Iterator[Any]:
    if not isinstance(record, Chunk):
        yield record
        return
    try:
        inner = breakup_chunk(record, validate_crc=True)
    except DAMAGE_ERRORS as exc:
        damaged.append(f"the chunk of log times {record.message_start_time}..{record.message_end_time} ns: "
                       f"{_why(exc)}")
        return
    yield from inner


def _indexed_after(f: IO[bytes], summary: Summary, end: int, damaged: list[str]) -> Iterator[Any]:
    """The chunks, metadata and attachments the summary indexes at or after byte ``end``, then the footer."""
    offsets = [(i.chunk_start_offset, "chunk") for i in summary.chunk_indexes]
    offsets += [(i.offset, "metadata") for i in summary.metadata_indexes]
    offsets += [(i.offset, "attachment") for i in summary.attachment_indexes]
    for offset, kind in sorted(offsets):
        if offset < end:
            continue
        f.seek(offset)
        try:
            record = next(iter(StreamReader(f, skip_magic=True, emit_chunks=True).records))
        except (*DAMAGE_ERRORS, StopIteration) as exc:
            damaged.append(f"the {kind} at byte {offset}: {_why(exc)}")
            continue
        yield from _opened(record, damaged)
    yield Footer(summary_start=0, summary_offset_start=0, summary_crc=0)  # the file did end: it has a summary


def _data_end(summary: Summary, f: IO[bytes]) -> int:
    """Where the data section's last indexed record ends (its DataEnd record follows)."""
    ends = [i.chunk_start_offset + i.chunk_length for i in summary.chunk_indexes]
    ends += [i.offset + i.length for i in summary.metadata_indexes]
    ends += [i.offset + i.length for i in summary.attachment_indexes]
    return max(ends, default=0)


def _why(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
