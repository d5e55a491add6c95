"""A chunked, indexed MCAP writer that takes messages in bulk: :class:`McapWriter`.

The file it writes is what ``mcap.writer.Writer`` (mcap-python) writes with its defaults: header,
schemas and channels (in the first chunk), zstd- or lz4-compressed chunks with their message indexes,
metadata records, and a summary section (schemas, channels, statistics, chunk indexes, metadata
indexes, summary offsets) with its CRC; the records themselves are :mod:`mcap.records`'s. The
difference is the per-message path: :meth:`add_message_arrays` (and :meth:`add_messages`) append many
message records at once (their headers one numpy record array, their index entries and counts by
channel with numpy, the chunk a list of byte strings joined once when it is written; ~1 us a message
all told), where the mcap writer's ``add_message`` costs ~8 us a message in Python. zstd runs at
``zstd_level`` (1 by default: ~1.7x faster than the level 3 of ``zstandard.compress``, files ~5 %
larger). Faster settings, measured on the 7 chunks (7.6 MB) of a case-4 run, best of 12: level 1
14.2-15.2 ms, 1.64 MB; level -2 / -3 12.5-13.3 ms, +26 %; level 1 with target_length 1 / 2
12.8-13.2 / 12.1-12.3 ms, +12 / +20 %; lz4 11-13 ms, +113 %: at most ~3 ms of a run's ~50 ms of
writing for a quarter more file, so level 1 stays. The CRC of a chunk (``zlib.crc32``) is ~0.3 ms per MB.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
import numpy as np
from mcap.records import (Channel, ChunkIndex, DataEnd, Footer, Header, Metadata, MetadataIndex, Schema,
                          Statistics, SummaryOffset)

__all__ = ["McapWriter", "MAGIC"]

MAGIC = b"\x89MCAP0\r\n"
_MSG = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time
_MSG_DTYPE = np.dtype([("op", "u1"), ("len", "<u8"), ("cid", "<u2"), ("seq", "<u4"), ("t", "<u8"), ("pub", "<u8")])
assert _MSG_DTYPE.itemsize == _MSG.size
_MSG_INDEX = struct.Struct("<BQHI")  # opcode, record length, channel id, records' byte length


class McapWriter:
    """Write an MCAP file to the binary ``stream`` (see the module docstring)."""

    def __init__(self, stream, chunk_size: int = 1024 * 1024, compression: str = "zstd", zstd_level: int = 1):
        if compression not in ("zstd", "lz4", ""):
            raise ValueError(f"compression must be 'zstd', 'lz4' or '', got {compression!r}")
        self._stream = stream
        self._chunk_size = int(chunk_size)
        self._compression = compression
        if compression == "zstd":
            import zstandard

            self._compress = zstandard.ZstdCompressor(level=zstd_level).compress
        elif compression == "lz4":
            import lz4.frame

            self._compress = lz4.frame.compress
        else:
            self._compress = None
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk: list = []  # the records of the open chunk (byte strings)
        self._chunk_len = 0  # their bytes
        self._index: dict[int, list] = {}  # channel -> [(log times, offsets in the chunk) arrays, ...]
        self._t0 = self._t1 = None  # the open chunk's message time range
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = defaultdict(int)
        self._start = self._end = None
        self._chunk_count = 0
        self._metadata_count = 0
        self._pos = 0  # bytes written to the stream

    # -- output ---------------------------------------------------------
    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._pos += len(data)

    @staticmethod
    def _record(rec) -> bytes:
        b = RecordBuilder()
        rec.write(b)
        return b.end()

    def start(self, profile: str = "", library: str = "") -> None:
        self._write(MAGIC)
        self._write(self._record(Header(profile=profile, library=library)))

    # -- schemas, channels, metadata ------------------------------------
    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        s = Schema(id=sid, name=name, encoding=encoding, data=data)
        self._schemas[sid] = s
        self._add_record(self._record(s))
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata=None) -> int:
        cid = len(self._channels) + 1
        c = Channel(id=cid, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                    metadata=dict(metadata or {}))
        self._channels[cid] = c
        self._add_record(self._record(c))
        return cid

    def _add_record(self, rec: bytes) -> None:
        self._chunk.append(rec)
        self._chunk_len += len(rec)

    def add_metadata(self, name: str, data) -> None:
        rec = self._record(Metadata(name=name, metadata=dict(data)))
        self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(rec), name=name))
        self._metadata_count += 1
        self._write(rec)

    # -- messages -------------------------------------------------------
    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        self.add_messages([(channel_id, sequence, log_time, data)])

    def add_messages(self, messages) -> None:
        """Append ``(channel id, sequence, log time, data)`` messages (publish time = log time), in order.

        In bulk: the message headers of a run of messages as one numpy record array, their index entries
        and counts by channel with numpy, the chunk kept as a list of byte strings joined once when it is
        written; a chunk is closed after the message that takes it past ``chunk_size``, as one at a time."""
        messages = messages if isinstance(messages, list) else list(messages)
        if messages:
            cids, seqs, ts, datas = zip(*messages)
            self.add_message_arrays(np.array(cids, dtype=np.int64), np.array(seqs, dtype=np.int64),
                                    np.array(ts, dtype=np.uint64), datas)

    def add_message_arrays(self, cid, seqs, t, datas) -> None:
        """:meth:`add_messages` with the channel ids, sequences and log times as arrays (n,), and the
        messages' data a sequence of n byte strings."""
        n = len(datas)
        if n == 0:
            return
        cid = np.asarray(cid, dtype=np.int64)
        t = np.asarray(t).astype(np.uint64)
        lens = np.fromiter(map(len, datas), dtype=np.int64, count=n)
        rec = lens + _MSG.size
        start = 0
        while start < n:
            ends = self._chunk_len + np.cumsum(rec[start:])  # the chunk's length after each message
            full = int(np.searchsorted(ends, self._chunk_size, side="right"))  # the first one past the size
            stop = n if full >= n - start else start + full + 1
            m = stop - start
            h = np.empty(m, dtype=_MSG_DTYPE)
            h["op"], h["len"], h["cid"] = 5, lens[start:stop] + (_MSG.size - 9), cid[start:stop]
            h["seq"], h["t"], h["pub"] = seqs[start:stop], t[start:stop], t[start:stop]
            hb = memoryview(h.tobytes())
            pieces = [None] * (2 * m)
            pieces[0::2] = [hb[i:i + _MSG.size] for i in range(0, m * _MSG.size, _MSG.size)]
            pieces[1::2] = datas[start:stop]
            self._chunk += pieces
            offs = ends[:m] - rec[start:stop]
            c, tt = cid[start:stop], t[start:stop]
            u, first, counts = np.unique(c, return_index=True, return_counts=True)
            for j in np.argsort(first, kind="stable").tolist():  # the channels in order of first message
                ch = int(u[j])
                sel = c == ch
                self._index.setdefault(ch, []).append((tt[sel], offs[sel]))
                self._counts[ch] += int(counts[j])
            lo, hi = int(tt.min()), int(tt.max())
            self._t0 = lo if self._t0 is None else min(self._t0, lo)
            self._t1 = hi if self._t1 is None else max(self._t1, hi)
            self._chunk_len = int(ends[m - 1])
            if self._chunk_len > self._chunk_size:
                self._finish_chunk()
            start = stop

    def _chunk_record(self, t0: int, t1: int, data: bytes) -> tuple[bytes, bytes]:
        """The Chunk record of the uncompressed records ``data``: (its head, the compressed data), the
        bytes ``mcap.records.Chunk`` writes (head + data) without copying the data into one string."""
        comp = self._compress(data) if self._compress else data
        c = self._compression.encode()
        head = struct.pack(f"<BQQQQI I{len(c)}sQ".replace(" ", ""), Opcode.CHUNK, 8 * 3 + 4 + 4 + len(c) + 8 + len(comp),
                           t0, t1, len(data), zlib.crc32(data), len(c), c, len(comp))
        return head, comp

    def _finish_chunk(self) -> None:
        if not self._chunk:
            return
        if not self._index:  # only schemas and channels: they go out with the first messages
            return
        data = b"".join(self._chunk)
        if self._start is None or self._t0 < self._start:
            self._start = self._t0
        if self._end is None or self._t1 > self._end:
            self._end = self._t1
        head, comp = self._chunk_record(self._t0, self._t1, data)
        start = self._pos
        self._write(head)
        self._write(comp)
        offsets, parts, at = {}, [], self._pos
        for cid, ix in self._index.items():  # MessageIndex records: (log time, offset) pairs, u64 each
            pairs = np.empty((sum(len(t) for t, _ in ix), 2), dtype="<u8")
            pairs[:, 0] = np.concatenate([t for t, _ in ix])
            pairs[:, 1] = np.concatenate([o for _, o in ix])
            recs = pairs.tobytes()
            part = _MSG_INDEX.pack(0x07, 6 + len(recs), cid, len(recs)) + recs
            offsets[cid] = at
            at += len(part)
            parts.append(part)
        idx = b"".join(parts)
        self._write(idx)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._t0, message_end_time=self._t1, chunk_start_offset=start,
            chunk_length=len(head) + len(comp), message_index_offsets=offsets, message_index_length=len(idx),
            compression=self._compression, compressed_size=len(comp), uncompressed_size=len(data)))
        self._chunk_count += 1
        self._chunk = []
        self._chunk_len = 0
        self._index = {}
        self._t0 = self._t1 = None

    # -- the end ------------------------------------------------------------
    def finish(self) -> None:
        """Write the last chunk and the summary section; the stream is left open."""
        self._finish_chunk()
        if self._chunk:  # schemas and channels without any message: one chunk of their own
            self._t0 = self._t1 = 0
            self._index = {}
            data = b"".join(self._chunk)
            head, comp = self._chunk_record(0, 0, data)
            start = self._pos
            self._write(head)
            self._write(comp)
            self._chunk_indexes.append(ChunkIndex(
                message_start_time=0, message_end_time=0, chunk_start_offset=start, chunk_length=len(head) + len(comp),
                message_index_offsets={}, message_index_length=0, compression=self._compression,
                compressed_size=len(comp), uncompressed_size=len(data)))
            self._chunk_count += 1
            self._chunk = []
            self._chunk_len = 0
        self._write(self._record(DataEnd(data_section_crc=0)))
        summary_start = self._pos
        b = RecordBuilder()
        offsets = []

        def group(opcode, records):
            at = b.count
            for r in records:
                r.write(b)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + at, group_length=b.count - at))

        n = sum(self._counts.values())
        stats = Statistics(message_count=n, schema_count=len(self._schemas), channel_count=len(self._channels),
                           attachment_count=0, metadata_count=self._metadata_count, chunk_count=self._chunk_count,
                           message_start_time=self._start or 0, message_end_time=self._end or 0,
                           channel_message_counts=dict(self._counts))
        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        offset_start = summary_start + b.count
        for o in offsets:
            o.write(b)
        summary = b.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, offset_start), crc)
        self._write(summary)
        self._write(self._record(Footer(summary_start=summary_start, summary_offset_start=offset_start,
                                        summary_crc=crc)))
        self._write(MAGIC)
