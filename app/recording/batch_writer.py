"""``add_messages``: mcap's ``Writer.add_message`` for a batch: the same bytes, far less Python.

mcap packs a message field by field with a seek back for its length: that was most of the
recording's cost. A batch holds ``Block``s instead: many messages of one channel as rows of one
byte table, each row a whole MCAP message record (``RecordTable`` makes them; a lone message is
a block of one). A block goes into the open chunk with one write per chunk it spans, with
mcap's own bookkeeping. It uses the writer's private state, so it falls back to the public
method when that is not there (tests/test_recording_messages.py compares bytes).
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.records import MessageIndex
from mcap.writer import Writer

_MESSAGE = struct.Struct("<BQHIQQ")
"""Opcode 0x05, record length, channel id, sequence (0), log time, publish time."""
MESSAGE_OPCODE, MESSAGE_FIELDS, _INDEX_OPCODE = 0x05, 2 + 4 + 8 + 8, 0x07
"""A message record's opcode and the length of its fields before the data (channel to publish time)."""
_HEADER_SIZE = _MESSAGE.size
_ZERO = np.zeros(1, dtype=np.int64)


@dataclass(frozen=True, slots=True)
class Block:
    """Messages of one channel laid out as complete MCAP message records, one after the other.

    ``data``: 1-D uint8, each record ``_MESSAGE`` (with ``channel`` and the message's time as log
    and publish time) followed by the CDR data; ``ends``: where each record ends in ``data``;
    ``times``: the log times (ns, int64), in record order.
    """

    channel: int
    times: np.ndarray
    data: np.ndarray
    ends: np.ndarray

    @classmethod
    def of_message(cls, channel: int, time_ns: int, data: bytes) -> Block:
        """One message (log and publish time ``time_ns``) as a block of one record."""
        record = _MESSAGE.pack(MESSAGE_OPCODE, MESSAGE_FIELDS + len(data), channel, 0, time_ns, time_ns) + data
        return cls(channel, np.array([time_ns], dtype=np.int64), np.frombuffer(record, dtype=np.uint8),
                   np.array([len(record)]))

    @classmethod
    def of_rows(cls, channel: int, times: np.ndarray, rows: np.ndarray) -> Block:
        """Records of one size: the rows of ``rows`` (n, width)."""
        n, width = rows.shape
        return cls(channel, times, rows.reshape(-1), np.arange(width, (n + 1) * width, width))

    def __len__(self) -> int:
        return len(self.times)

    def messages(self) -> Iterator[tuple[int, int, bytes]]:
        """The block as ``(channel, time_ns, data)`` messages."""
        start = 0
        for t, end in zip(self.times.tolist(), self.ends.tolist(), strict=True):
            yield self.channel, t, self.data[start + _HEADER_SIZE:end].tobytes()
            start = end


class Batch:
    """Blocks in the order they go into the file; ``len`` counts messages."""

    def __init__(self) -> None:
        self.items: list[Block] = []
        self._messages = 0

    def add(self, channel: int, time_ns: int, data: bytes) -> None:
        self.add_block(Block.of_message(channel, time_ns, data))

    def add_block(self, block: Block) -> None:
        if len(block):
            self.items.append(block)
            self._messages += len(block)

    def __len__(self) -> int:
        return self._messages

    def __iter__(self) -> Iterator[tuple[int, int, bytes]]:
        for block in self.items:
            yield from block.messages()


def record_header(channel: int, data_length: int) -> bytes:
    """A message record's first bytes for ``channel`` and data of ``data_length`` (times zero)."""
    return _MESSAGE.pack(MESSAGE_OPCODE, MESSAGE_FIELDS + data_length, channel, 0, 0, 0)


LOG_TIME_OFFSET, PUBLISH_TIME_OFFSET = 15, 23
"""Where a message record's log and publish times lie (bytes from the opcode)."""


class _PackedIndex(MessageIndex):
    """A chunk's message index for one channel, packed in one call (mcap's writes 8 bytes a call).

    Its ``records`` are ``(time, offset)`` pairs of ints (mcap's own ``add_message`` appends those
    too) and, for a block's records, pairs of arrays (times, offsets).
    """

    def write(self, stream: RecordBuilder) -> None:
        records = self.records
        if not any(isinstance(r[0], np.ndarray) for r in records):
            n = 16 * len(records)
            stream.write(struct.pack(f"<BQHI{n // 8}Q", _INDEX_OPCODE, 6 + n, self.channel_id, n,
                                     *[v for pair in records for v in pair]))
            return
        times = np.concatenate([r[0] if isinstance(r[0], np.ndarray) else [r[0]] for r in records])
        offsets = np.concatenate([r[1] if isinstance(r[1], np.ndarray) else [r[1]] for r in records])
        pairs = np.empty((len(times), 2), dtype="<u8")
        pairs[:, 0], pairs[:, 1] = times, offsets
        n = 16 * len(pairs)
        stream.write(struct.pack("<BQHI", _INDEX_OPCODE, 6 + n, self.channel_id, n))
        stream.write(pairs.tobytes())


def add_messages(writer: Writer, chunk_size: int, batch: Batch) -> None:
    """Add a ``Batch``'s messages (log and publish time both the message's time).

    A chunk takes messages up to the one that carries it past ``chunk_size`` (as mcap's own
    writer does); each block's run of records in a chunk is written to it in one go.
    """
    builder, stats, finalize = (getattr(writer, f"_Writer__{name}", None)
                                for name in ("chunk_builder", "statistics", "maybe_finalize_chunk"))
    if builder is None or stats is None or finalize is None:
        for channel, t, data in batch:
            writer.add_message(channel, t, data, t)
        return
    chunk = _Chunk(builder, stats, finalize, chunk_size)
    for block in batch.items:
        chunk.add_block(block)


class _Chunk:
    """The writer's open chunk, with mcap's bookkeeping (indexes, statistics) for what is added."""

    def __init__(self, builder, stats, finalize, chunk_size: int) -> None:  # noqa: ANN001 - mcap's private state
        self.builder, self.stats, self.finalize, self.chunk_size = builder, stats, finalize, chunk_size

    def _index(self, channel: int) -> list:
        indices = self.builder.message_indices
        index = indices.get(channel)
        if index is None:
            index = indices[channel] = _PackedIndex(channel_id=channel, records=[])
        return index.records

    def _added(self, taken: int, lo: int, hi: int) -> None:
        stats, builder = self.stats, self.builder
        if stats.message_count == 0 or lo < stats.message_start_time:
            stats.message_start_time = lo
        stats.message_end_time = max(stats.message_end_time, hi)
        stats.message_count += taken
        if builder.num_messages == 0 or lo < builder.message_start_time:
            builder.message_start_time = lo
        builder.message_end_time = max(builder.message_end_time, hi)
        builder.num_messages += taken

    def add_block(self, block: Block) -> None:
        times, data, ends = block.times, block.data, block.ends
        starts = np.concatenate((_ZERO, ends[:-1]))
        n, i, first = len(times), 0, 0
        while i < n:
            buf = self.builder.record_writer._buffer
            offset = buf.tell()
            # Records up to the one that carries the chunk past chunk_size, as add_messages does
            # (mostly the whole rest of the block).
            room = self.chunk_size - offset
            if n - i == 1 or int(ends[-2]) - first <= room:
                j = n
            else:
                j = min(n, i + 1 + int(np.searchsorted(ends[i:] - first, room, side="right")))
            part, last = times[i:j], int(ends[j - 1])
            self._index(block.channel).append((part, starts[i:j] + (offset - first)))
            self.stats.channel_message_counts[block.channel] += j - i
            buf.write(data[first:last].data)  # a memoryview: BytesIO takes a numpy array's buffer 5x slower
            self._added(j - i, int(part.min()), int(part.max()))
            i, first = j, last
            if buf.tell() > self.chunk_size:
                self.finalize()
