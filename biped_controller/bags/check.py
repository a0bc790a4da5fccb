"""Check a bag without changing it (``biped bag check BAG``), and the one careful MCAP reader
that recover and replay share. No rclpy here.

:class:`McapScan` reads an MCAP file record by record (a read-only memory map) and trusts
nothing it has not verified:

- the footer and the summary only if the footer sits before the closing magic and the
  summary's CRC (``Footer.summary_crc``) passes;
- a chunk only if its fields fit its record, it decompresses to exactly its
  ``uncompressed_size`` and its ``uncompressed_crc`` passes (a chunk without a CRC cannot
  be checked; that is reported);
- a record whose length runs past the next chunk the summary lists, or past the end of the
  data, as corrupt.

A chunk that fails is skipped, not the rest of the file: the scan goes on at the end of the
chunk when its framing still parses, else at the next chunk the (verified) summary lists,
else at the next byte offset that parses as a chunk whose CRC passes. What is skipped is kept
as :class:`Dropped` (byte range, messages -- counted from the chunk's message index records
or the summary's statistics when those read -- and log-time range).

:func:`check` turns a scan into a :class:`BagReport` (chunks, CRCs, truncation, counts,
metadata.yaml); :func:`main` prints it: exit code 0 healthy, 1 damaged, 2 not a bag.
"""
from __future__ import annotations

import io
import mmap
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Tuple

import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.summary import Summary

from biped_planner import checks

from .files import MCAP_MAGIC, BagError, bag_file, bag_metadata

#: Bytes of the footer record: opcode, length, summary start, summary offset start, CRC.
FOOTER_RECORD = 1 + 8 + 8 + 8 + 4
#: Bytes of a record's opcode and length prefix.
PREFIX = 1 + 8
#: Chunk fields before the compression string: start, end, uncompressed size, CRC, str length.
_CHUNK_FIXED = 8 + 8 + 8 + 4 + 4
#: Compressions a chunk may name (the mcap library decodes these).
COMPRESSIONS = ("", "zstd", "lz4")
#: Largest record (and decompressed chunk) the scan will load, as the mcap reader's default.
RECORD_SIZE_LIMIT = 4 * 2**30

_KNOWN = {int(op) for op in Opcode}
_PARSERS = {
    Opcode.HEADER: Header.read, Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read,
    Opcode.MESSAGE_INDEX: MessageIndex.read, Opcode.METADATA: Metadata.read,
    Opcode.ATTACHMENT: Attachment.read, Opcode.DATA_END: DataEnd.read,
    Opcode.STATISTICS: Statistics.read, Opcode.CHUNK_INDEX: ChunkIndex.read,
    Opcode.ATTACHMENT_INDEX: AttachmentIndex.read, Opcode.METADATA_INDEX: MetadataIndex.read,
    Opcode.SUMMARY_OFFSET: SummaryOffset.read, Opcode.FOOTER: Footer.read,
}


class _Bad(Exception):
    """A record that does not read; the message says why (one line)."""


class _Exact(ReadDataStream):
    """A ReadDataStream that refuses short reads (the mcap one returns what there is)."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise _Bad(f"the record ends {length - len(data)} bytes early")
        return data


#: What the mcap record parsers and the decompressors raise on damaged bytes.
_DECODE_ERRORS: Tuple[type, ...] = (McapError, struct.error, UnicodeDecodeError, ValueError,
                                    OverflowError, RuntimeError, KeyError)
try:
    import zstandard
    _DECODE_ERRORS += (zstandard.ZstdError,)
except ImportError:  # pragma: no cover - mcap's requirements include it
    zstandard = None
try:
    import lz4.frame as lz4_frame
except ImportError:  # pragma: no cover
    lz4_frame = None


def _parse(opcode: int, body: bytes):
    """The record ``opcode`` from exactly ``body`` (its bytes after the length prefix)."""
    stream = _Exact(io.BytesIO(body))
    try:
        if opcode == Opcode.MESSAGE:
            return Message.read(stream, len(body))
        return _PARSERS[opcode](stream)
    except _Bad:
        raise
    except _DECODE_ERRORS as exc:
        raise _Bad(_why(exc)) from None


def _why(exc: BaseException) -> str:
    """One line for an exception of a parser or decompressor."""
    text = str(exc)
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


# ----------------------------------------------------------------------------- chunks
@dataclass
class ChunkFields:
    """The fields of a chunk record as they read (not verified: the CRC covers the data)."""
    start_ns: int
    end_ns: int
    uncompressed_size: int
    crc: int
    compression: str
    data_start: int     #: file offset of the (compressed) data
    data_end: int       #: file offset just past it: where the chunk's own fields end


def read_chunk_fields(mm, body_start: int, limit: int) -> ChunkFields:
    """The fields of the chunk record whose body starts at ``body_start``; the data must end
    by ``limit``. Raises _Bad (internal) when they do not fit."""
    if body_start + _CHUNK_FIXED > limit:
        raise _Bad("the chunk's header runs past the end of the data")
    start, end, usize, crc, clen = struct.unpack_from("<QQQII", mm, body_start)
    p = body_start + _CHUNK_FIXED
    if clen > 16 or p + clen + 8 > limit:
        raise _Bad(f"the chunk's compression field is damaged (length {clen})")
    try:
        compression = bytes(mm[p:p + clen]).decode("utf-8")
    except UnicodeDecodeError:
        raise _Bad("the chunk's compression field is damaged (not text)") from None
    if compression not in COMPRESSIONS:
        raise _Bad(f"the chunk names an unknown compression {compression!r}")
    (dlen,) = struct.unpack_from("<Q", mm, p + clen)
    d0 = p + clen + 8
    if dlen > limit - d0:
        raise _Bad(f"the chunk's data ({dlen} bytes) runs past the end of the data")
    if usize > RECORD_SIZE_LIMIT:
        raise _Bad(f"the chunk's uncompressed size {usize} is beyond any chunk")
    return ChunkFields(start, end, usize, crc, compression, d0, d0 + dlen)


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    """The chunk data decompressed, no more than ``size`` + 1 bytes of it."""
    try:
        if compression == "zstd":
            if zstandard is None:
                raise _Bad("zstd chunks need the zstandard module")
            reader = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data))
            pieces, total = [], 0
            while total <= size:                  # memory bounded by the stated size
                piece = reader.read(min(1 << 20, size + 1 - total))
                if not piece:
                    break
                pieces.append(piece)
                total += len(piece)
            return b"".join(pieces)
        if compression == "lz4":
            if lz4_frame is None:
                raise _Bad("lz4 chunks need the lz4 module")
            return lz4_frame.LZ4FrameDecompressor().decompress(data, max_length=size + 1)
    except _Bad:
        raise
    except _DECODE_ERRORS as exc:
        raise _Bad(f"the chunk does not decompress ({_why(exc)})") from None
    return data


def open_chunk(mm, fields: ChunkFields) -> list:
    """The records inside a chunk (Schema, Channel, Message), after checking that its data
    decompresses to exactly its uncompressed size and its CRC passes. Raises _Bad."""
    data = _decompress(bytes(mm[fields.data_start:fields.data_end]), fields.compression,
                       fields.uncompressed_size)
    if len(data) != fields.uncompressed_size:
        raise _Bad(f"the chunk decompresses to {len(data)} bytes, its header says "
                   f"{fields.uncompressed_size}")
    if fields.crc != 0:
        actual = zlib.crc32(data)
        if actual != fields.crc:
            raise _Bad(f"CRC mismatch (recorded {fields.crc:#010x}, computed {actual:#010x})")
    records = []
    p = 0
    while p < len(data):
        if p + PREFIX > len(data):
            raise _Bad("the chunk's last record is cut short")
        opcode, length = struct.unpack_from("<BQ", data, p)
        if length > len(data) - p - PREFIX:
            raise _Bad(f"a record inside the chunk runs past its end (opcode {opcode:#04x})")
        body = data[p + PREFIX:p + PREFIX + length]
        if opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
            records.append(_parse(opcode, body))
        p += PREFIX + length
    return records


class ChunkError(BagError):
    """A chunk that does not read (replay skips it); the message says which and why."""


def read_indexed_chunk(mm, index: ChunkIndex) -> list:
    """The records of the chunk a (verified) chunk index points at, checked as
    :func:`open_chunk` does. Raises :class:`ChunkError` naming the chunk."""
    offset = index.chunk_start_offset
    try:
        if offset + PREFIX > len(mm) or mm[offset] != Opcode.CHUNK:
            raise _Bad("no chunk record at that offset")
        return open_chunk(mm, read_chunk_fields(mm, offset + PREFIX, len(mm)))
    except _Bad as exc:
        raise ChunkError(f"chunk at byte {offset}: {exc}") from None


def indexed_message_count(mm, index: ChunkIndex, channel_ids=None) -> Optional[int]:
    """Messages of a chunk (on ``channel_ids``; None: all) by its message index records, which
    sit outside the chunk; None when one of them does not read or the chunk has none."""
    if not index.message_index_offsets:
        return None
    total = 0
    for cid, offset in index.message_index_offsets.items():
        if channel_ids is not None and cid not in channel_ids:
            continue
        try:
            if offset + PREFIX > len(mm) or mm[offset] != Opcode.MESSAGE_INDEX:
                return None
            (length,) = struct.unpack_from("<Q", mm, offset + 1)
            if length > len(mm) - offset - PREFIX:
                return None
            rec = _parse(Opcode.MESSAGE_INDEX,
                         bytes(mm[offset + PREFIX:offset + PREFIX + length]))
        except _Bad:
            return None
        if rec.channel_id != cid:
            return None
        total += len(rec.records)
    return total


# ----------------------------------------------------------------------------- footer, summary
@dataclass
class Tail:
    """The end of an MCAP file: footer and summary, and how far they can be trusted."""
    footer: Optional[Footer] = None
    footer_state: str = "missing"            #: "ok" or why not
    summary: Optional[Summary] = None        #: None unless present and verified
    summary_state: str = "missing"           #: "ok", "absent" (the footer says none) or why not
    data_limit: Optional[int] = None         #: where the data section ends (verified tail only)


def read_tail(mm) -> Tail:
    """Read and verify the footer (before the closing magic) and the summary (its CRC, then
    every record in it)."""
    size = len(mm)
    tail = Tail()
    footer_at = size - len(MCAP_MAGIC) - FOOTER_RECORD
    if footer_at < len(MCAP_MAGIC) or bytes(mm[size - len(MCAP_MAGIC):]) != MCAP_MAGIC:
        tail.footer_state = "missing (the file does not end with the MCAP magic: truncated?)"
        return tail
    opcode, length = struct.unpack_from("<BQ", mm, footer_at)
    if opcode != Opcode.FOOTER or length != FOOTER_RECORD - PREFIX:
        tail.footer_state = f"damaged (no footer record at byte {footer_at})"
        return tail
    footer = _parse(Opcode.FOOTER, bytes(mm[footer_at + PREFIX:footer_at + FOOTER_RECORD]))
    tail.footer, tail.footer_state = footer, "ok"
    start = footer.summary_start
    if start and not len(MCAP_MAGIC) <= start <= footer_at:
        tail.summary_state = f"damaged (the footer's summary start {start} is outside the file)"
        return tail
    if footer.summary_crc:
        actual = zlib.crc32(mm[start or footer_at:footer_at + PREFIX + 16])
        if actual != footer.summary_crc:
            tail.summary_state = (f"damaged (summary CRC mismatch: recorded "
                                  f"{footer.summary_crc:#010x}, computed {actual:#010x})")
            return tail
    if not start:
        tail.summary_state, tail.data_limit = "absent (the footer says there is none)", footer_at
        return tail
    summary = Summary()
    p = start
    try:
        while p < footer_at:
            if p + PREFIX > footer_at:
                raise _Bad("a record is cut short")
            op, length = struct.unpack_from("<BQ", mm, p)
            if length > footer_at - p - PREFIX:
                raise _Bad(f"a record at byte {p} runs into the footer")
            if op in _PARSERS and op not in (Opcode.FOOTER, Opcode.HEADER):
                rec = _parse(op, bytes(mm[p + PREFIX:p + PREFIX + length]))
                if isinstance(rec, Schema):
                    summary.schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    summary.channels[rec.id] = rec
                elif isinstance(rec, Statistics):
                    summary.statistics = rec
                elif isinstance(rec, ChunkIndex):
                    summary.chunk_indexes.append(rec)
                elif isinstance(rec, AttachmentIndex):
                    summary.attachment_indexes.append(rec)
                elif isinstance(rec, MetadataIndex):
                    summary.metadata_indexes.append(rec)
            p += PREFIX + length
    except _Bad as exc:
        tail.summary_state = f"damaged ({exc})"
        return tail
    bad = [ci.chunk_start_offset for ci in summary.chunk_indexes
           if not len(MCAP_MAGIC) <= ci.chunk_start_offset < start]
    if bad:
        tail.summary_state = f"damaged (chunk index points outside the data: byte {bad[0]})"
        return tail
    tail.summary, tail.summary_state, tail.data_limit = summary, "ok", start
    return tail


def read_summary(path) -> Tuple[Summary, Path]:
    """The verified summary of a bag's (one) MCAP file and the file; :class:`BagError` (one
    line, naming what to run) when the file has no footer, no summary or a damaged one."""
    src = bag_file(path)
    with open(src, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        tail = read_tail(mm)
    if tail.footer_state != "ok":
        raise BagError(f"bag: {src} is not a finished MCAP file: footer {tail.footer_state}; "
                       f"run `biped bag recover` on it first")
    if tail.summary is None:
        raise BagError(f"bag: {src} has no usable summary: {tail.summary_state}; "
                       f"run `biped bag recover` on it first")
    return tail.summary, src


# ----------------------------------------------------------------------------- the scan
@dataclass
class ChunkInfo:
    """One chunk of the data section, as the scan found it."""
    offset: int                 #: byte offset of its record
    length: int                 #: bytes of its record (opcode and length prefix included)
    compression: str
    messages: Optional[int]     #: messages in it (a damaged one: by its message index, if any)
    start_ns: Optional[int]     #: log-time range (its messages'; a damaged one: its index's)
    end_ns: Optional[int]
    error: Optional[str] = None  #: None: it decompressed and its CRC passed
    crc: bool = True            #: it carries a CRC

    @property
    def ok(self) -> bool:
        """The chunk read and its CRC passed (or it has none)."""
        return self.error is None


@dataclass
class Dropped:
    """A part of the file the scan could not use: what was lost there."""
    offset: int                 #: first byte not used
    end: int                    #: byte after the last one not used
    messages: Optional[int]     #: messages lost (None: unknown)
    start_ns: Optional[int]     #: their log-time range (None: unknown)
    end_ns: Optional[int]
    reason: str
    bounded: bool = False       #: the range is that of the kept messages around it
    counted: bool = False       #: ``messages`` came from the summary (no recount)

    def line(self, t0_ns: Optional[int] = None) -> str:
        """One line: bytes, messages, log-time range (in s after ``t0_ns``; None: in ns since
        the epoch), why."""
        n = "an unknown number of" if self.messages is None else str(self.messages)
        when = ""
        if self.start_ns is not None and self.end_ns is not None:
            if t0_ns is None:
                a, b, unit = str(self.start_ns), str(self.end_ns), " ns"
            else:
                a = f"{(self.start_ns - t0_ns) / 1e9:.3f}"
                b = f"{(self.end_ns - t0_ns) / 1e9:.3f}"
                unit = " s into the bag"
            when = (f", between {a} and {b}{unit}" if self.bounded
                    else f", log time {a} .. {b}{unit}")
        return f"bytes {self.offset}..{self.end}: {n} messages dropped{when} ({self.reason})"


class McapScan:
    """One read-only pass over an MCAP file (see the module docstring).

    Iterate :meth:`records` for the verified Schema, Channel, Message and Metadata records in
    file order (a Message only after its Channel, a Channel after its Schema, taken from the
    verified summary when their own chunk was lost); afterwards the attributes describe the
    file: ``chunks``, ``dropped``, ``problems``, ``counts`` (messages per channel id),
    ``channels``, ``tail``, ``header``, ``data_end``, ``truncated``, ``rosbag2_metadata``.
    """

    def __init__(self, path):
        self.path = Path(path)
        self.size = self.path.stat().st_size
        self.header: Optional[Header] = None
        self.tail = Tail()
        self.chunks: List[ChunkInfo] = []
        self.dropped: List[Dropped] = []
        self.problems: List[str] = []
        self.schemas: Dict[int, Schema] = {}
        self.channels: Dict[int, Channel] = {}
        self.counts: Dict[int, int] = {}
        self.orphans: Dict[int, int] = {}         #: messages of channels never defined
        self.data_end = False                     #: the DataEnd record was reached
        self.truncated = False                    #: the file ends inside the data section
        self.rosbag2_metadata: Optional[dict] = None
        self.other_metadata = 0                   #: metadata records other than rosbag2's
        self.attachments = 0
        self.start_ns: Optional[int] = None
        self.end_ns: Optional[int] = None
        self._last_ns: Optional[int] = None        # log time of the last message kept
        self._open_drop: Optional[Dropped] = None  # counts the message indexes after it
        self._unbounded: List[Dropped] = []        # waiting for the next kept message's time
        self._index_offsets: List[int] = []
        self._index: Dict[int, ChunkIndex] = {}
        self._done = False

    @property
    def messages(self) -> int:
        """Messages kept (verified)."""
        return sum(self.counts.values())

    def run(self) -> "McapScan":
        """Scan without keeping the records (what :func:`check` does)."""
        for _rec in self.records():
            pass
        return self

    # ------------------------------------------------------------------ the pass
    def records(self) -> Iterator:
        """The verified records (see the class docstring); the scan runs as they are taken."""
        if self._done:
            raise RuntimeError("a scan runs once")
        self._done = True
        with open(self.path, "rb") as fh, \
                mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            yield from self._scan(mm)
        self._finish()

    def _scan(self, mm) -> Iterator:
        self.tail = read_tail(mm)
        summary = self.tail.summary
        if summary is not None:
            self._index = {ci.chunk_start_offset: ci for ci in summary.chunk_indexes}
            self._index_offsets = sorted(self._index)
        limit = self.tail.data_limit if self.tail.data_limit is not None else len(mm)
        pos = len(MCAP_MAGIC)
        try:
            op, b0, b1 = self._frame(mm, pos, limit)
            if op != Opcode.HEADER:
                raise _Bad(f"the first record is not a header (opcode {op:#04x})")
            self.header = _parse(op, bytes(mm[b0:b1]))
            pos = b1
        except _Bad as exc:
            pos = self._lose(mm, pos, limit, f"header: {exc}")
        while pos is not None and pos < limit:
            try:
                op, b0, b1 = self._frame(mm, pos, limit)
            except _Bad as exc:
                pos = self._lose(mm, pos, limit, str(exc))
                continue
            if op == Opcode.CHUNK:
                pos = yield from self._chunk(mm, pos, b0, b1, limit)
                continue
            if op == Opcode.DATA_END:
                self.data_end = True
                try:
                    rec = _parse(op, bytes(mm[b0:b1]))
                except _Bad as exc:
                    self.problems.append(f"data end at byte {pos}: {exc}")
                    break
                if rec.data_section_crc and zlib.crc32(mm[:pos]) != rec.data_section_crc:
                    self.problems.append("data section CRC mismatch")
                if self.tail.data_limit is not None and b1 != limit:
                    self.problems.append(f"{limit - b1} bytes between the data end and the "
                                         f"summary")
                break
            if op == Opcode.FOOTER or (op not in _KNOWN and op < 0x80):
                pos = self._lose(mm, pos, limit, f"no valid record at byte {pos} "
                                                 f"(opcode {op:#04x})")
                continue
            if op not in _KNOWN or op == Opcode.MESSAGE_INDEX and self._open_drop is None:
                pos = b1                                   # private record; index of a kept chunk
                continue
            try:
                rec = _parse(op, bytes(mm[b0:b1]))
            except _Bad as exc:
                pos = self._lose(mm, pos, limit, f"record at byte {pos} (opcode {op:#04x}): "
                                                 f"{exc}")
                continue
            pos = b1
            if isinstance(rec, MessageIndex):
                self._count_index(rec)
            elif isinstance(rec, (Schema, Channel, Message, Metadata)):
                yield from self._take(rec)
            elif isinstance(rec, Attachment):
                self.attachments += 1
        if not self.data_end:
            self.truncated = self.tail.data_limit is None
            self.problems.append(
                f"the data section ends at byte {min(pos or limit, limit)} without its data end "
                f"record" + (" (the file is truncated: recorder killed?)" if self.truncated
                             else ""))

    def _frame(self, mm, pos: int, limit: int) -> Tuple[int, int, Optional[int]]:
        """(opcode, body start, body end) of the record at ``pos``; _Bad if it does not fit
        the data or (summary known) runs over a chunk the summary lists. A chunk whose stated
        length does not fit gets body end None: its own fields may still say where it ends."""
        if pos + PREFIX > limit:
            raise _Bad(f"a record at byte {pos} is cut short ({limit - pos} bytes left)")
        op, length = struct.unpack_from("<BQ", mm, pos)
        end = pos + PREFIX + length
        if length > limit - pos - PREFIX or length > RECORD_SIZE_LIMIT:
            if op == Opcode.CHUNK:
                return op, pos + PREFIX, None
            raise _Bad(f"the record at byte {pos} (opcode {op:#04x}) claims {length} bytes, "
                       f"{limit - pos - PREFIX} are left")
        if op != Opcode.CHUNK and self._next_indexed(pos + 1) < end:
            raise _Bad(f"the record at byte {pos} (opcode {op:#04x}) runs over the chunk at "
                       f"byte {self._next_indexed(pos + 1)}")
        return op, pos + PREFIX, end

    def _next_indexed(self, start: int) -> int:
        """The first chunk offset >= ``start`` the summary lists (a large number: none)."""
        import bisect

        i = bisect.bisect_left(self._index_offsets, start)
        return self._index_offsets[i] if i < len(self._index_offsets) else 1 << 63

    def _plausible(self, mm, p: int, limit: int, after: int) -> bool:
        """Whether the next record may start at ``p`` (the end of a record at ``after``)."""
        if p == limit:
            return True
        if p > limit or p + PREFIX > limit or self._next_indexed(after + 1) < p:
            return False
        op, length = struct.unpack_from("<BQ", mm, p)
        return (op in _KNOWN or op >= 0x80) and op != Opcode.HEADER \
            and length <= limit - p - PREFIX

    def _chunk(self, mm, pos: int, b0: int, b1: Optional[int], limit: int) -> Iterator:
        """Read the chunk record at ``pos`` (body from ``b0``; ``b1``: where its stated length
        ends, None if that does not fit); keep or drop it; return where the scan goes on."""
        index = self._index.get(pos)
        fields = None
        try:
            fields = read_chunk_fields(mm, b0, limit)
            inner = open_chunk(mm, fields)
        except _Bad as exc:
            if index is not None:                         # verified with the summary
                start, end = index.message_start_time, index.message_end_time
            elif fields is not None:
                start, end = fields.start_ns, fields.end_ns
            elif b0 + 16 <= limit:                        # the header of a cut-off chunk
                start, end = struct.unpack_from("<QQ", mm, b0)
            else:
                start = end = None
            if start is not None and (end < start or start == 0):
                start = end = None
            messages = indexed_message_count(mm, index) if index else None
            length = (b1 if b1 is not None else fields.data_end if fields else limit) - pos
            info = ChunkInfo(pos, length, fields.compression if fields else "?", messages,
                             start, end, error=str(exc), crc=bool(fields and fields.crc))
            self.chunks.append(info)
            self.problems.append(f"chunk {len(self.chunks)} at byte {pos}: {exc}")
            nxt = next((c for c in (b1, fields.data_end if fields else None)
                        if c is not None and self._plausible(mm, c, limit, pos)), None)
            if nxt is None:
                nxt = self._resync(mm, pos + 1, limit)
            cut = nxt is None and self.tail.data_limit is None and (
                b1 is None or b1 == limit or fields is None)
            self._add_drop(Dropped(pos, nxt if nxt is not None else limit, messages, start, end,
                                   "an incomplete chunk: the file ends inside it (truncated)"
                                   if cut else f"chunk {len(self.chunks)}: {exc}",
                                   counted=messages is not None))   # by the summary's index
            return nxt
        stated = b1 if b1 is not None else fields.data_end
        info = ChunkInfo(pos, stated - pos, fields.compression, 0, None, None,
                         crc=bool(fields.crc))
        self.chunks.append(info)
        if not fields.crc:
            self.problems.append(f"chunk {len(self.chunks)} at byte {pos} has no CRC: its "
                                 f"data cannot be checked")
        self._open_drop = None
        for rec in inner:
            if isinstance(rec, Message):
                info.messages += 1
                t = rec.log_time
                info.start_ns = t if info.start_ns is None else min(info.start_ns, t)
                info.end_ns = t if info.end_ns is None else max(info.end_ns, t)
            yield from self._take(rec)
        # where the next record starts: the chunk's own fields (its data decompressed to the
        # stated size and passed its CRC, so they are right), else its record length (padding)
        if b1 == fields.data_end and self._plausible(mm, b1, limit, pos):
            return b1
        if self._plausible(mm, fields.data_end, limit, pos):
            info.length = fields.data_end - pos
            self.problems.append(f"chunk {len(self.chunks)} at byte {pos}: its record length "
                                 f"is damaged ({'too large' if b1 is None else b1 - pos} "
                                 f"stated, its fields take {fields.data_end - pos} bytes); "
                                 f"its messages are intact")
            return fields.data_end
        if b1 is not None and self._plausible(mm, b1, limit, pos):
            return b1
        return self._lose(mm, fields.data_end, limit, "no record follows the chunk")

    def _resync(self, mm, start: int, limit: int) -> Optional[int]:
        """The next offset >= ``start`` where a chunk reads with its CRC passing: the next one
        the summary lists (verified summary), else found by trying every 0x06 byte."""
        if self._index_offsets:
            nxt = self._next_indexed(start)
            return nxt if nxt < limit else None
        p = start
        while True:
            p = mm.find(bytes([Opcode.CHUNK]), p, limit)
            if p < 0 or p + PREFIX + _CHUNK_FIXED > limit:
                return None
            try:
                (length,) = struct.unpack_from("<Q", mm, p + 1)
                fields = read_chunk_fields(mm, p + PREFIX, limit)
                if fields.data_end == p + PREFIX + length and fields.start_ns <= fields.end_ns \
                        and fields.crc:
                    open_chunk(mm, fields)
                    return p
            except _Bad:
                pass
            p += 1

    def _lose(self, mm, pos: int, limit: int, reason: str) -> Optional[int]:
        """Skip from ``pos`` to the next chunk that reads; note what is lost. Returns it."""
        nxt = self._resync(mm, pos + 1, limit)
        end = nxt if nxt is not None else limit
        if nxt is None and self.tail.data_limit is None and pos < limit:
            op = mm[pos]
            cut = pos + PREFIX > limit or \
                struct.unpack_from("<Q", mm, pos + 1)[0] > limit - pos - PREFIX
            if cut and op in _KNOWN and op not in (Opcode.CHUNK, Opcode.MESSAGE):
                self.problems.append(f"the file ends inside a {Opcode(op).name.lower()} record "
                                     f"at byte {pos} (truncated; it holds no message)")
                return None
        if nxt is None and limit == len(mm) and self.tail.data_limit is None:
            reason += " (the file ends here: truncated?)"
        self.problems.append(f"bytes {pos}..{end} skipped: {reason}")
        if end <= pos:
            return nxt
        covered = [self._index[o] for o in self._index_offsets if pos <= o < end]
        if covered:                     # chunks the (verified) summary lists: what they held
            counts = [indexed_message_count(mm, ci) for ci in covered]
            for ci, n in zip(covered, counts, strict=True):
                self.chunks.append(ChunkInfo(ci.chunk_start_offset, ci.chunk_length,
                                             ci.compression, n, ci.message_start_time,
                                             ci.message_end_time, error=reason))
            messages = None if None in counts else sum(counts)
            self._add_drop(Dropped(pos, end, messages,
                                   min(ci.message_start_time for ci in covered),
                                   max(ci.message_end_time for ci in covered), reason,
                                   counted=messages is not None))
        else:
            self._add_drop(Dropped(pos, end, None, None, None, reason))
        return nxt

    def _add_drop(self, drop: Dropped) -> None:
        if drop.start_ns is None:                 # bounded by the kept messages around it
            drop.start_ns, drop.bounded = self._last_ns, True
            self._unbounded.append(drop)
        self.dropped.append(drop)
        self._open_drop = drop

    def _count_index(self, rec: MessageIndex) -> None:
        """A message index record after a dropped chunk: count what was lost."""
        drop = self._open_drop
        if drop is None or drop.counted:
            return
        drop.messages = (drop.messages or 0) + len(rec.records)
        times = [t for t, _offset in rec.records]
        if times and not drop.bounded:
            drop.start_ns = min([drop.start_ns, *times] if drop.start_ns is not None else times)
            drop.end_ns = max([drop.end_ns, *times] if drop.end_ns is not None else times)

    def _take(self, rec) -> Iterator:
        summary = self.tail.summary
        if isinstance(rec, Schema):
            if rec.id not in self.schemas:
                self.schemas[rec.id] = rec
                yield rec
        elif isinstance(rec, Channel):
            if rec.id in self.channels:
                return
            if rec.schema_id and rec.schema_id not in self.schemas and summary is not None \
                    and rec.schema_id in summary.schemas:
                yield from self._take(summary.schemas[rec.schema_id])
            self.channels[rec.id] = rec
            yield rec
        elif isinstance(rec, Message):
            if rec.channel_id not in self.channels:
                if summary is None or rec.channel_id not in summary.channels:
                    self.orphans[rec.channel_id] = self.orphans.get(rec.channel_id, 0) + 1
                    return
                yield from self._take(summary.channels[rec.channel_id])
            self.counts[rec.channel_id] = self.counts.get(rec.channel_id, 0) + 1
            t = rec.log_time
            self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
            self.end_ns = t if self.end_ns is None else max(self.end_ns, t)
            self._last_ns = t
            while self._unbounded:
                self._unbounded.pop().end_ns = t
            yield rec
        elif isinstance(rec, Metadata):
            if rec.name == "rosbag2" and self.rosbag2_metadata is None:
                try:
                    meta = yaml.safe_load(rec.metadata.get("serialized_metadata", ""))
                except yaml.YAMLError:
                    meta = None
                if isinstance(meta, dict):
                    self.rosbag2_metadata = meta
            elif rec.name != "rosbag2":
                self.other_metadata += 1
            yield rec

    def _finish(self) -> None:
        """Cross-checks after the pass: the summary against what the data section holds."""
        for drop in self.dropped:
            if drop.bounded and drop.end_ns is None and drop.start_ns is not None:
                drop.end_ns = self.end_ns
            if drop.bounded and drop.start_ns is None and drop.end_ns is None:
                drop.bounded = False
        if self.orphans:
            n = sum(self.orphans.values())
            ids = ", ".join(str(c) for c in sorted(self.orphans))
            self.problems.append(f"{n} messages on channel(s) {ids}, whose definition was lost")
            self.dropped.append(Dropped(0, 0, n, None, None,
                                        f"their channel ({ids}) was defined in a dropped part"))
        summary = self.tail.summary
        if summary is None:
            if self.tail.footer_state != "ok":
                self.problems.append(f"footer: {self.tail.footer_state}")
            elif not self.tail.summary_state.startswith("absent"):
                self.problems.append(f"summary: {self.tail.summary_state}")
            else:
                self.problems.append("summary: absent (readers cannot seek in the file)")
            return
        found = {c.offset for c in self.chunks}
        missing = [o for o in self._index_offsets if o not in found]
        if missing:
            self.problems.append(f"the summary lists {len(missing)} chunk(s) the scan did not "
                                 f"find (first at byte {missing[0]})")
        stats = summary.statistics
        if stats is None:
            return
        unknown = [d for d in self.dropped if d.messages is None]
        known = sum(d.messages for d in self.dropped if d.messages is not None)
        lost = stats.message_count - self.messages - known
        if len(unknown) == 1 and lost >= 0:
            unknown[0].messages = lost                    # the statistics say how many
        elif not self.dropped and stats.message_count != self.messages:
            self.problems.append(f"the summary counts {stats.message_count} messages, the "
                                 f"chunks hold {self.messages}")
        if not self.dropped and stats.chunk_count != len(self.chunks):
            self.problems.append(f"the summary counts {stats.chunk_count} chunks, the data "
                                 f"section holds {len(self.chunks)}")


# ----------------------------------------------------------------------------- the report
@dataclass
class BagReport:
    """What :func:`check` found; ``healthy`` when ``problems`` is empty."""
    bag: Path
    file: Path
    size_bytes: int
    profile: Optional[str]
    library: Optional[str]
    chunks: List[ChunkInfo]
    dropped: List[Dropped]
    messages: int                          #: messages that read (verified)
    topics: Dict[str, int]                 #: of them, per topic
    start_ns: Optional[int]
    end_ns: Optional[int]
    data_end: bool                         #: the data section's end record was reached
    truncated: bool                        #: the file ends inside its data section
    footer: str                            #: "ok" or what is wrong with it
    summary: str                           #: "ok" or what is wrong with it
    metadata: str                          #: metadata.yaml: "ok", "missing", ... , "n/a"
    problems: List[str] = field(default_factory=list)   #: of the MCAP file
    metadata_problem: Optional[str] = None  #: of metadata.yaml (a folder bag only)
    rosbag2_metadata: Optional[dict] = None  #: the metadata the file carries (rosbag2 record)
    bag_metadata: Optional[dict] = None      #: metadata.yaml's, when it reads

    @property
    def mcap_healthy(self) -> bool:
        """The MCAP file is whole: every chunk read and passed its CRC, footer and summary
        verified, nothing skipped."""
        return not self.problems

    @property
    def healthy(self) -> bool:
        """The MCAP file is whole and (a folder bag) metadata.yaml reads and names it."""
        return not self.problems and self.metadata_problem is None

    @property
    def lost_messages(self) -> Optional[int]:
        """Messages in the dropped parts (None: some count is unknown)."""
        counts = [d.messages for d in self.dropped]
        return None if any(n is None for n in counts) else sum(counts)

    def lines(self) -> List[str]:
        """The human report, one item per line."""
        good = [c for c in self.chunks if c.ok]
        bad = [c for c in self.chunks if not c.ok]
        out = [f"bag: {self.bag} (file {self.file.name}, {self.size_bytes} bytes)",
               f"header: profile {self.profile!r}, library {self.library!r}"
               if self.profile is not None else "header: unreadable",
               f"chunks: {len(self.chunks)} ({len(good)} pass their CRC, {len(bad)} damaged)"]
        for i, c in enumerate(self.chunks, 1):
            if not c.ok:
                out.append(f"  chunk {i} at byte {c.offset}: {c.error}")
        span = ((self.end_ns - self.start_ns) / 1e9
                if self.start_ns is not None and self.end_ns is not None else 0.0)
        out.append(f"messages: {self.messages} readable on {len(self.topics)} topics, "
                   f"{span:.3f} s")
        for topic, n in sorted(self.topics.items()):
            out.append(f"  {topic}: {n}")
        if self.dropped:
            lost = self.lost_messages
            out.append(f"dropped: {len(self.dropped)} part(s), "
                       f"{'an unknown number of' if lost is None else lost} messages")
            out.extend(f"  {d.line(self.start_ns)}" for d in self.dropped)
        out.append(f"data end: {'reached' if self.data_end else 'missing'}"
                   + (" (truncated)" if self.truncated else ""))
        out.append(f"footer: {self.footer}")
        out.append(f"summary: {self.summary}")
        out.append(f"metadata.yaml: {self.metadata}")
        if self.healthy:
            out.append("healthy")
        else:
            problems = self.problems + ([self.metadata_problem] if self.metadata_problem
                                        else [])
            out.append(f"damaged: {len(problems)} problem(s)")
            out.extend(f"  - {p}" for p in problems)
        return out


def check(bag) -> BagReport:
    """Read the bag (folder or .mcap file) without changing anything and report on it.
    Raises :class:`BagError` when it is not a bag at all (no MCAP file, not MCAP)."""
    src = bag_file(bag)
    scan = McapScan(src).run()
    topics: Dict[str, int] = {}
    for cid, n in scan.counts.items():
        topics[scan.channels[cid].topic] = topics.get(scan.channels[cid].topic, 0) + n
    metadata, metadata_problem, info = "n/a (a bare .mcap file)", None, None
    if Path(bag).is_dir():
        try:
            info = bag_metadata(bag)
        except BagError as exc:
            metadata = metadata_problem = str(exc).removeprefix("bag: ")
        else:
            if info is None:
                metadata = "missing"
                metadata_problem = f"metadata.yaml: missing in {bag}"
            else:
                metadata = _metadata_state(info, src, scan)
                if metadata != "ok":
                    metadata_problem = f"metadata.yaml: {metadata}"
    tail = scan.tail
    summary_state = tail.summary_state if tail.footer_state == "ok" else "not read (no footer)"
    return BagReport(
        bag=Path(bag), file=src, size_bytes=scan.size,
        profile=scan.header.profile if scan.header else None,
        library=scan.header.library if scan.header else None,
        chunks=scan.chunks, dropped=scan.dropped, messages=scan.messages, topics=topics,
        start_ns=scan.start_ns, end_ns=scan.end_ns, data_end=scan.data_end,
        truncated=scan.truncated, footer=tail.footer_state, summary=summary_state,
        metadata=metadata, problems=scan.problems, metadata_problem=metadata_problem,
        rosbag2_metadata=scan.rosbag2_metadata, bag_metadata=info)


def _metadata_state(info: dict, src: Path, scan: McapScan) -> str:
    """"ok", or what is wrong with a readable metadata.yaml."""
    files = info.get("relative_file_paths")
    names = [Path(str(f)).name for f in files] if isinstance(files, list) else []
    if src.name not in names:
        return f"relative_file_paths {names} do not name {src.name}"
    count = info.get("message_count")
    if not scan.problems and isinstance(count, int) and count != scan.messages:
        return f"message_count {count}, the file holds {scan.messages}"
    return "ok"


def main(argv=None) -> int:
    """``biped bag check BAG``: print the report; 0 healthy, 1 damaged, 2 not a bag."""
    import sys

    ap = checks.OneLineParser(prog="biped bag check",
                                 description="report on a bag's MCAP file without changing it: "
                                             "chunks, CRCs, truncation, counts, metadata.yaml")
    ap.add_argument("bag", help="bag folder or .mcap file")
    args = ap.parse_args(argv)
    try:
        report = check(args.bag)
    except (OSError, ValueError) as exc:
        sys.stderr.write(f"biped bag check: error: {exc}\n")
        return 2
    sys.stdout.write("\n".join(report.lines()) + "\n")
    return 0 if report.healthy else 1


if __name__ == "__main__":
    raise SystemExit(main())
