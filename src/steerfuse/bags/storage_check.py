"""Checksums and structure checks of rosbag2 storage files (mcap chunk CRCs, sqlite3).

rosbags verifies an mcap chunk's CRC when it decompresses the chunk, but its error does
not say which chunk; `locate_mcap_damage` walks the file with the `mcap` library and names
the first chunk that fails (its number, byte offset and log-time span). `mcap_crc_note`
says when a file's chunks carry no CRC (then damage inside them cannot be detected).
A sqlite3 bag is checked with `PRAGMA integrity_check` (its pages, not its payload).
"""

from __future__ import annotations

import sqlite3
import zlib
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader, get_chunk_data_stream


def storage_files(path: Path) -> list[Path]:
    """The .db3 / .mcap files of a rosbag2 folder (or the bare file itself)."""
    if path.is_dir():
        return sorted(p for p in path.iterdir() if p.suffix in (".db3", ".mcap"))
    return [path]


def sqlite_problem(path: Path) -> str | None:
    """None when `PRAGMA integrity_check` passes, else its first complaint."""
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    except sqlite3.Error as exc:
        return f"cannot open sqlite3 database ({exc})"
    try:
        rows = con.execute("PRAGMA integrity_check").fetchall()
    except sqlite3.DatabaseError as exc:
        return f"sqlite3 database damaged ({exc})"
    finally:
        con.close()
    if rows and rows[0][0] == "ok":
        return None
    first = rows[0][0] if rows else "no answer"
    return f"sqlite3 integrity_check failed ({len(rows)} problem(s), first: {first})"


def _span(chunk: Chunk) -> str:
    return f"log time {chunk.message_start_time / 1e9:.6f}..{chunk.message_end_time / 1e9:.6f}s"


def locate_mcap_damage(path: Path) -> str | None:
    """The first damaged chunk (or record) of an mcap file, in words; None if none is found."""
    n = 0
    try:
        with path.open("rb") as fh:
            for record in StreamReader(fh, emit_chunks=True).records:
                if not isinstance(record, Chunk):
                    continue
                n += 1
                try:
                    stream, _ = get_chunk_data_stream(record, validate_crc=False)
                    data = stream.read(record.uncompressed_size)
                except Exception as exc:  # a damaged zstd / lz4 stream
                    return f"mcap chunk {n} ({_span(record)}) does not decompress ({exc})"
                if record.uncompressed_crc and zlib.crc32(data) != record.uncompressed_crc:
                    return (
                        f"mcap chunk {n} ({_span(record)}): CRC mismatch (stored "
                        f"{record.uncompressed_crc:#010x}, data {zlib.crc32(data):#010x})"
                    )
    except (McapError, EOFError, ValueError, OSError) as exc:
        return f"mcap record structure damaged after chunk {n} ({type(exc).__name__}: {exc})"
    return None


def mcap_crc_note(path: Path) -> str | None:
    """A note when the file's chunks carry no CRC (read from the summary, no data read)."""
    try:
        with path.open("rb") as fh:
            summary = SeekingReader(fh).get_summary()
            if summary is None or not summary.chunk_indexes:
                return None
            missing = 0
            for idx in summary.chunk_indexes:
                fh.seek(idx.chunk_start_offset + 1 + 8 + 24)
                if int.from_bytes(fh.read(4), "little") == 0:
                    missing += 1
    except Exception:  # a damaged summary: the reader reports the damage itself
        return None
    if missing:
        return f"{missing} of {len(summary.chunk_indexes)} mcap chunks carry no CRC (not verified)"
    return None
