"""Random-access index of uwrl dataset MCAPs, built once and cached beside the data (``index.json``).

A file is walked record by record (no summary needed, so a truncated file works the same way):
its ``uwrl.dataset`` metadata, its channels, and for each chunk its byte offset and length and the
frames whose messages it holds. A frame is kept when its ``/uwrl/frame`` marker and every required
topic (:func:`uwrl.data.format.required_topics`) were found in complete chunks; the walk stops at the
first record that is cut short or fails its CRC. What stopped it is the entry's ``damage`` (one
phrase, ``None`` for a whole file: data end, footer and closing magic reached); the entry also
holds the file's ``sha256`` (hashed in the same read), which :mod:`uwrl.data.integrity` compares
with the manifest's.

The cache holds one entry per file keyed by its path relative to the dataset root and is reused
while the file's size and modification time are unchanged; a changed file is walked again.
"""
from __future__ import annotations

import hashlib
import json
import os
import struct
from io import BytesIO
from pathlib import Path
from typing import Any, Iterable

from . import format as F

__all__ = ["INDEX_NAME", "INDEX_VERSION", "scan_file", "load_index", "build_index", "dataset_files", "read_chunk",
           "manifest_files", "sha256_of", "unreadable", "NOT_MCAP", "NO_META"]

INDEX_NAME = "index.json"
INDEX_VERSION = 2                   # 2: entries carry sha256 and damage
_MAGIC = b"\x89MCAP0\r\n"
NOT_MCAP = "not an MCAP file (no MCAP magic at byte 0)"
NO_META = f"no '{F.META}' metadata before the first chunk"


def _error(msg: str):

    return F.DatasetError(msg)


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


def sha256_of(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class _HashedReader:
    """Reads a file front to back and hashes every byte on the way (skipped ones too): one pass
    gives both the walk and the sha256."""

    def __init__(self, f):
        self.f, self.h, self.pos = f, hashlib.sha256(), 0

    def read(self, n: int) -> bytes:
        b = self.f.read(n)
        self.h.update(b)
        self.pos += len(b)
        return b

    def skip(self, n: int) -> None:
        while n > 0:
            n -= len(self.read(min(n, 1 << 20))) or n

    def finish(self) -> str:
        while self.read(1 << 20):
            pass
        return self.h.hexdigest()


def scan_file(path: str | Path) -> dict[str, Any]:
    """Walk one dataset MCAP; returns its index entry (see the module docstring). A damaged file
    is an entry with ``damage`` set (``meta`` None when no uwrl metadata came before it: then
    :func:`unreadable` tells a foreign file from a damaged one); a uwrl dataset of another format
    version is a one-line DatasetError."""
    from mcap.data_stream import ReadDataStream
    from mcap.opcode import Opcode
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import CRCValidationError

    path = Path(path)
    st = path.stat()
    size = st.st_size
    meta, schemas, channels, chunks = None, {}, {}, []
    found: dict[int, dict[str, Any]] = {}
    damage, ended = None, False
    with open(path, "rb") as raw:
        f = _HashedReader(raw)
        if f.read(8) != _MAGIC:
            damage = NOT_MCAP
        pos = 8
        while damage is None:
            head = f.read(9)
            if len(head) < 9:
                damage = f"no footer (ends at byte {size} inside the data)"
                break
            op, length = struct.unpack("<BQ", head)
            if pos + 9 + length > size:
                damage = f"no footer (cut short at byte {size}, inside the record at byte {pos})"
                break
            if op in (Opcode.DATA_END, Opcode.FOOTER):
                ended = True
                break
            if op not in (Opcode.METADATA, Opcode.CHUNK, Opcode.CHANNEL, Opcode.SCHEMA):
                f.skip(length)
                pos += 9 + length
                continue
            body = f.read(length)
            if op == Opcode.CHUNK:
                if meta is None:
                    damage = NO_META
                    break
                try:
                    records = _chunk_records(body)
                except CRCValidationError:
                    damage = f"chunk at byte {pos} fails its CRC"
                    break
                except Exception as e:       # a garbled header: the decompressor or the parser gives up
                    damage = f"chunk at byte {pos} unreadable ({type(e).__name__})"
                    break
            else:
                try:
                    rec = {Opcode.METADATA: Metadata, Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel}[op].read(
                        ReadDataStream(BytesIO(body)))
                except Exception as e:
                    damage = f"record at byte {pos} unreadable ({type(e).__name__})"
                    break
                records = [rec]
                if isinstance(rec, Metadata) and rec.name == F.META:
                    meta = dict(rec.metadata)
            ci = len(chunks)
            if op == Opcode.CHUNK:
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
        sha256 = f.finish()
        raw.seek(max(size - 8, 0))
        closed = raw.read(8) == _MAGIC and size > 16
    if damage is None and not (ended and closed):
        damage = "no footer (no closing MCAP magic)"
    if meta is None and damage is None:
        damage = NO_META
    if meta is not None and (meta.get("format") != F.FORMAT or int(meta.get("version", -1)) != F.VERSION):
        raise _error(f"{path}: dataset format {meta.get('format')} v{meta.get('version')}, this reader reads "
                     f"{F.FORMAT} v{F.VERSION} (fix: re-record it with make dataset)")
    frames, dropped = [], 0
    required = set(F.required_topics(meta))
    for t in sorted(found):
        fr = found[t]
        if fr["info"] is None or not required <= fr["topics"]:
            dropped += 1
            continue
        frames.append({"t": int(t), "chunks": sorted(fr["chunks"]), **fr["info"]})
    return {"size": size, "mtime_ns": st.st_mtime_ns, "sha256": sha256, "complete": damage is None,
            "damage": damage, "meta": meta,
            "channels": {str(k): [v[0], schemas.get(v[1], "")] for k, v in channels.items()},
            "chunks": chunks, "frames": frames, "incomplete_frames": dropped}


def _repair(root: Path) -> str:
    return F.repair_command(root)


def unreadable(path: Path, entry: dict) -> Exception | None:
    """The one-line error for a file that is no uwrl dataset MCAP at all (not an MCAP, or no uwrl
    metadata), to raise when it was given as a loose file; None for a dataset file."""
    if entry.get("meta") is not None:
        return None
    if entry.get("damage") == NOT_MCAP:
        return _error(f"{path}: not an MCAP file (fix: pass a dataset recorded by make dataset DATASET=<name>)")
    return _foreign(path)


def manifest_files(root: Path) -> list[dict] | None:
    """The ``files`` rows of ``root/manifest.json`` (path, split, scene_seed, frames, bytes, sha256),
    None when there is no manifest; an unreadable one is a one-line DatasetError."""
    man = Path(root) / "manifest.json"
    if not man.is_file():
        return None
    try:
        rows = json.loads(man.read_text())["files"]
        for r in rows:
            str(r["path"]), int(r["frames"]), int(r["bytes"]), str(r["sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        raise _error(f"{man}: unreadable manifest (fix: re-record: make dataset DATASET={Path(root).name} "
                     f"ARGS=\"overwrite=true\")") from None
    return rows


def dataset_files(root: Path, missing_ok: bool = False) -> list[Path]:
    """The MCAPs of a dataset directory: the manifest's files (each must exist unless ``missing_ok``),
    else every *.mcap below."""
    root = Path(root)
    rows = manifest_files(root)
    if rows is not None:
        listed = [root / r["path"] for r in rows]
        missing = [p for p in listed if not p.is_file()]
        if missing and not missing_ok:
            raise _error(f"{missing[0]}: listed in {root / 'manifest.json'} but missing "
                         f"(fix: {_repair(root)} re-records it)")
        return listed
    files = sorted(root.rglob("*.mcap"))
    if not files:
        raise _error(f"{root}: no dataset MCAP files (fix: make dataset DATASET={root.name})")
    return files


def load_index(root: Path, files: list[Path], rescan: Iterable[str] = ()) -> tuple[dict[str, dict], list[str]]:
    """{relative path: entry} for ``files`` (under ``root``), from the cache when still valid (and
    not named in ``rescan``); returns also the files (re)walked now. The cache is rewritten
    atomically when anything changed."""
    root, rescan = Path(root), set(rescan)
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
        if e is None or e.get("size") != st.st_size or e.get("mtime_ns") != st.st_mtime_ns or rel in rescan:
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
