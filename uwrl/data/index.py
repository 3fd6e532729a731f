"""Random-access index of uwrl dataset MCAPs, built once and cached beside the data (``index.json``).

A file is walked record by record (no summary needed, so a truncated file works the same way):
its ``uwrl.dataset`` metadata, its channels, and for each chunk its byte offset and length and the
frames whose messages it holds. A frame is kept when its ``/uwrl/frame`` marker and every required
topic (:data:`uwrl.data.format.REQUIRED`) were found in complete chunks; the walk stops at the
first record that is cut short or fails its CRC (the tail of a killed recording), so a truncated
file yields every frame of its complete chunks.

The cache holds one entry per file keyed by its path relative to the dataset root and is reused
while the file's size and modification time are unchanged; a changed file is walked again.
"""
from __future__ import annotations

import json
import os
import struct
from io import BytesIO
from pathlib import Path
from typing import Any

from . import format as F

__all__ = ["INDEX_NAME", "INDEX_VERSION", "scan_file", "load_index", "build_index", "dataset_files", "read_chunk"]

INDEX_NAME = "index.json"
INDEX_VERSION = 1
_MAGIC = b"\x89MCAP0\r\n"


def _error(msg: str):
    from .record import DatasetError

    return DatasetError(msg)


def _foreign(path: Path) -> Exception:
    return _error(f"{path}: not a uwrl dataset MCAP (no '{F.META}' metadata) "
                  f"(fix: record one with make dataset DATASET=<name> and pass data/<name>/ or its .mcap files)")


def _chunk_records(body: bytes):
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk
    from mcap.stream_reader import breakup_chunk

    return breakup_chunk(Chunk.read(ReadDataStream(BytesIO(body))), validate_crc=True)


def read_chunk(f, offset: int, length: int):
    """The records of the chunk whose record starts at byte ``offset`` (opcode), body ``length`` bytes."""
    f.seek(offset + 9)
    body = f.read(length)
    if len(body) != length:
        raise EOFError("chunk cut short")
    return _chunk_records(body)


def scan_file(path: str | Path) -> dict[str, Any]:
    """Walk one dataset MCAP; returns its index entry (see the module docstring)."""
    from mcap.data_stream import ReadDataStream
    from mcap.exceptions import McapError
    from mcap.opcode import Opcode
    from mcap.records import Channel, Message, Metadata, Schema

    path = Path(path)
    st = path.stat()
    size = st.st_size
    meta, schemas, channels, chunks = None, {}, {}, []
    found: dict[int, dict[str, Any]] = {}
    with open(path, "rb") as f:
        if f.read(8) != _MAGIC:
            raise _error(f"{path}: not an MCAP file (fix: pass a dataset recorded by make dataset DATASET=<name>)")
        pos = 8
        while True:
            head = f.read(9)
            if len(head) < 9:
                break
            op, length = struct.unpack("<BQ", head)
            if pos + 9 + length > size:
                break                                              # cut short: the killed tail
            if op in (Opcode.DATA_END, Opcode.FOOTER):
                break
            if op not in (Opcode.METADATA, Opcode.CHUNK, Opcode.CHANNEL, Opcode.SCHEMA):
                f.seek(length, 1)
                pos += 9 + length
                continue
            body = f.read(length)
            stream = ReadDataStream(BytesIO(body))
            if op == Opcode.METADATA:
                m = Metadata.read(stream)
                if m.name == F.META:
                    meta = dict(m.metadata)
            elif op == Opcode.SCHEMA:
                s = Schema.read(stream)
                schemas[s.id] = s.name
            elif op == Opcode.CHANNEL:
                c = Channel.read(stream)
                channels[c.id] = (c.topic, c.schema_id)
            else:
                if meta is None:
                    raise _foreign(path)
                try:
                    records = _chunk_records(body)
                except (McapError, ValueError, struct.error, EOFError, KeyError):   # bad CRC, garbled chunk
                    break
                ci = len(chunks)
                chunks.append([pos, length])
                for r in records:
                    if isinstance(r, Schema):
                        schemas[r.id] = r.name
                    elif isinstance(r, Channel):
                        channels[r.id] = (r.topic, r.schema_id)
                    elif isinstance(r, Message):
                        topic = channels.get(r.channel_id, ("?", 0))[0]
                        fr = found.setdefault(r.log_time, {"chunks": set(), "topics": set(), "info": None})
                        fr["chunks"].add(ci)
                        fr["topics"].add(topic)
                        if topic == F.FRAME:
                            fr["info"] = json.loads(r.data)
            pos += 9 + length
        f.seek(max(size - 8, 0))
        complete = f.read(8) == _MAGIC and size > 16
    if meta is None:
        raise _foreign(path)
    if meta.get("format") != F.FORMAT or int(meta.get("version", -1)) != F.VERSION:
        raise _error(f"{path}: dataset format {meta.get('format')} v{meta.get('version')}, this reader reads "
                     f"{F.FORMAT} v{F.VERSION} (fix: re-record it with make dataset)")
    frames, dropped = [], 0
    for t in sorted(found):
        fr = found[t]
        if fr["info"] is None or not set(F.REQUIRED) <= fr["topics"]:
            dropped += 1
            continue
        frames.append({"t": int(t), "chunks": sorted(fr["chunks"]), **fr["info"]})
    return {"size": size, "mtime_ns": st.st_mtime_ns, "complete": bool(complete), "meta": meta,
            "channels": {str(k): [v[0], schemas.get(v[1], "")] for k, v in channels.items()},
            "chunks": chunks, "frames": frames, "incomplete_frames": dropped}


def dataset_files(root: Path) -> list[Path]:
    """The MCAPs of a dataset directory: the manifest's files (each must exist), else every *.mcap below."""
    man = root / "manifest.json"
    if man.is_file():
        try:
            listed = [root / f["path"] for f in json.loads(man.read_text())["files"]]
        except (OSError, ValueError, KeyError, TypeError):
            raise _error(f"{man}: unreadable manifest (fix: re-record: make dataset DATASET={root.name} "
                         f"ARGS=\"overwrite=true\")") from None
        missing = [p for p in listed if not p.is_file()]
        if missing:
            raise _error(f"{missing[0]}: listed in {man} but missing (fix: re-record: make dataset "
                         f"DATASET={root.name} ARGS=\"overwrite=true\")")
        return listed
    files = sorted(root.rglob("*.mcap"))
    if not files:
        raise _error(f"{root}: no dataset MCAP files (fix: make dataset DATASET={root.name})")
    return files


def load_index(root: Path, files: list[Path]) -> tuple[dict[str, dict], list[str]]:
    """{relative path: entry} for ``files`` (under ``root``), from the cache when still valid; returns
    also the files (re)walked now. The cache is rewritten atomically when anything changed."""
    root = Path(root)
    idx_path = root / INDEX_NAME
    cached: dict[str, dict] = {}
    if idx_path.is_file():
        try:
            data = json.loads(idx_path.read_text())
            if data.get("version") == INDEX_VERSION:
                cached = data.get("files", {})
        except (OSError, ValueError):
            cached = {}
    out, walked = {}, []
    for p in files:
        rel = os.path.relpath(p, root)
        st = p.stat()
        e = cached.get(rel)
        if e is None or e.get("size") != st.st_size or e.get("mtime_ns") != st.st_mtime_ns:
            e = scan_file(p)
            walked.append(rel)
        out[rel] = e
    stale = [k for k in cached if k not in out and not (root / k).is_file()]
    if walked or stale:
        keep = {k: v for k, v in cached.items() if k not in out and k not in stale}
        tmp = idx_path.with_name(f".{INDEX_NAME}.{os.getpid()}.tmp")
        try:
            tmp.write_text(json.dumps({"version": INDEX_VERSION, "files": {**keep, **out}}, separators=(",", ":")))
            os.replace(tmp, idx_path)
        except OSError:          # a read-only dataset: the index lives in memory only
            tmp.unlink(missing_ok=True)
    return out, walked


def build_index(root: str | Path) -> dict[str, dict]:
    root = Path(root)
    return load_index(root, dataset_files(root))[0]
