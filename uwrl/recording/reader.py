"""RunReader: a run's MCAP back as numpy arrays, including a killed run's file.

A complete file is read through its index (SeekingReader); a truncated one
is streamed (NonSeekingReader), which recovers every chunk written in full.
"""

import json
import math
import struct
import warnings
from pathlib import Path

import cv2
import numpy as np
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, SeekingReader

from . import topics as T

_MAGIC = b"\x89MCAP0\r\n"
_FIX = "fix: pass the run.mcap that uwrl's RunRecorder wrote"


class RecordingError(ValueError):
    """A recording that cannot be used; the message names the file and the fix."""


def _xyzq(v, q):
    return np.array([v.x, v.y, v.z, q.x, q.y, q.z, q.w])


def _image(msg):
    if hasattr(msg, "format"):  # CompressedImage: cv2 gives BGR, uwrl keeps RGB
        a = cv2.imdecode(np.frombuffer(msg.data, np.uint8), cv2.IMREAD_UNCHANGED)
        return cv2.cvtColor(a, cv2.COLOR_BGR2RGB) if a.ndim == 3 else a
    dtype, ch = T.RAW_ENCODINGS[msg.encoding]
    rows = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.step)
    a = rows[:, : msg.width * ch * dtype.itemsize].copy().view(dtype)
    return a.reshape((msg.height, msg.width, ch) if ch > 1 else (msg.height, msg.width))


decode_image = _image   # Raw/CompressedImage message -> array (RGB order), shared with uwrl.data


# schema -> per-message array, for the topics that episode() returns
_ARRAYS = {
    T.RAW_IMAGE: _image,
    T.COMPRESSED_IMAGE: _image,
    T.POSE: lambda m: _xyzq(m.pose.position, m.pose.orientation),
    T.POSES: lambda m: np.array([_xyzq(p.position, p.orientation) for p in m.poses]).reshape(-1, 7),
    T.TRANSFORM: lambda m: _xyzq(m.translation, m.rotation),
    # boxes: (K, 14) = centre xyz, quaternion xyzw, size xyz, colour rgba
    T.SCENE: lambda m: np.array([[*_xyzq(c.pose.position, c.pose.orientation), c.size.x, c.size.y, c.size.z,
                                  c.color.r, c.color.g, c.color.b, c.color.a]
                                 for e in m.entities for c in e.cubes], float).reshape(-1, 14),
}


def _decode(schema, data):
    return T.PROTOBUF[schema].FromString(data) if schema in T.PROTOBUF else json.loads(data)


class RunReader:
    """Reads one run.mcap; every query is a fresh pass, so nothing big is cached."""

    def __init__(self, path):
        self.path = Path(path)
        if not self.path.is_file():
            raise RecordingError(f"{self.path}: no such recording ({_FIX}; check the run directory)")
        with open(self.path, "rb") as f:
            head = f.read(len(_MAGIC))
            f.seek(max(f.seek(0, 2) - len(_MAGIC), 0))
            tail = f.read()
        if head != _MAGIC:
            raise RecordingError(f"{self.path}: not an MCAP file ({_FIX})")
        self._summary = self._read_summary() if tail == _MAGIC else None
        self._episodes = None
        self._topics = self._count_topics()
        if self._summary is None:
            n = sum(c for _, c in self._topics.values())
            warnings.warn(f"{self.path}: truncated recording (killed run?); "
                          f"recovered {n} messages from its complete chunks", stacklevel=2)

    def _read_summary(self):
        try:
            with open(self.path, "rb") as f:
                return SeekingReader(f).get_summary()
        except (McapError, OSError, ValueError, struct.error):
            return None

    def _stream(self, method, **kw):
        """Yield from a reader method; in a truncated file stop at the broken tail."""
        with open(self.path, "rb") as f:
            if self._summary is not None:
                yield from getattr(SeekingReader(f, validate_crcs=True), method)(**kw)
                return
            try:
                yield from getattr(NonSeekingReader(f, validate_crcs=True), method)(**kw)
            except (McapError, struct.error, ValueError):
                return  # a cut record (short read, bad CRC): every complete chunk came before it

    def _messages(self, topics=None, start=None, end=None):
        """(topic, schema, log_time, decoded) in log-time order (file order if truncated)."""
        for schema, channel, m in self._stream(
                "iter_messages", topics=topics, starting_at=start, ending_at=end,
                log_time_order=self._summary is not None):
            yield channel.topic, schema.name, m.log_time, _decode(schema.name, m.data)

    def raw_messages(self):
        """(schema name, topic, log_time, payload bytes) of every message, for copying a run's
        recording into a new file when the run is resumed."""
        for schema, channel, m in self._stream("iter_messages", log_time_order=self._summary is not None):
            yield schema.name, channel.topic, m.log_time, m.data

    def _count_topics(self):
        if self._summary is not None:
            s = self._summary
            counts = s.statistics.channel_message_counts if s.statistics else {}
            return {c.topic: (s.schemas[c.schema_id].name, counts.get(c.id, 0))
                    for c in s.channels.values()}
        out = {}
        for schema, channel, _ in self._stream("iter_messages", log_time_order=False):
            out[channel.topic] = (schema.name, out.get(channel.topic, (None, 0))[1] + 1)
        return out

    def topics(self):
        """{topic: (schema name, message count)}."""
        return dict(self._topics)

    def metadata(self):
        return {m.name: dict(m.metadata) for m in self._stream("iter_metadata")}

    def scalars(self):
        """{metric name: (frames, values)} over the whole run."""
        rows = {}
        for _, _, _, msg in self._messages([T.SCALARS_TOPIC]):
            for name, v in msg["values"].items():
                rows.setdefault(name, []).append((msg["frames"], v))
        return {k: (np.array([f for f, _ in r], np.int64), np.array([v for _, v in r], float))
                for k, r in rows.items()}

    def _index(self):
        """{episode: record} from the markers and steps; an end-less episode stops at the next begin."""
        if self._episodes is None:
            eps, steps = {}, []
            for topic, _, t, msg in self._messages([T.EPISODE_TOPIC, T.STEP_TOPIC]):
                if topic == T.STEP_TOPIC:
                    steps.append((msg["episode"], t, msg["reward"]))
                    continue
                e = eps.setdefault(msg["episode"], {
                    "episode": msg["episode"], "kind": msg["kind"], "n_steps": 0, "return": 0.0,
                    "info": {}, "begin": None, "end": None, "t_lo": math.inf, "t_hi": -math.inf})
                e[msg["event"]] = t
                e["info"].update(msg["info"])
            eps = {n: e for n, e in eps.items() if e["begin"] is not None}
            for n, t, r in steps:
                if n in eps:
                    e = eps[n]
                    e["n_steps"] += 1
                    e["return"] += r
                    e["t_lo"], e["t_hi"] = min(e["t_lo"], t), max(e["t_hi"], t)
            order = sorted(eps.values(), key=lambda e: e["begin"])
            for e, nxt in zip(order, order[1:] + [None]):
                if e["end"] is None:
                    e["end"] = math.inf if nxt is None else nxt["begin"] - 1
            self._episodes = {e["episode"]: e for e in order}
        return self._episodes

    def episodes(self):
        """[{episode, kind, n_steps, return, info}] in the order they began."""
        keys = ("episode", "kind", "n_steps", "return", "info")
        return [{k: e[k] for k in keys} for e in self._index().values()]

    def episode(self, n):
        """Arrays of episode n: steps by their episode field, other topics by its time interval.

        Keys: step, action, reward, done, log_time, q_values (when recorded), ``extra/<key>``
        for each numeric entry of the steps' extra (e.g. ``extra/state``), and per
        image / pose / poses / transform topic its stacked array plus "<topic>.log_time".
        """
        e = self._index().get(n)
        if e is None:
            have = ", ".join(map(str, self._index())) or "none"
            raise RecordingError(f"{self.path}: no episode {n} (fix: pick one of: {have})")
        begin, end = e["begin"], e["end"]
        lo, hi = min(begin, e["t_lo"]), max(end, e["t_hi"])
        wanted = [t for t, (s, _) in self._topics.items() if s in _ARRAYS] + [T.STEP_TOPIC]
        steps, series = [], {}
        for topic, schema, t, msg in self._messages(
                wanted, lo, None if hi == math.inf else int(hi)):
            if topic == T.STEP_TOPIC:
                if msg["episode"] == n:
                    steps.append((t, msg))
            elif begin <= t <= end:
                series.setdefault(topic, []).append((t, _ARRAYS[schema](msg)))
        steps.sort(key=lambda x: x[0])
        out = {
            "step": np.array([m["step"] for _, m in steps], np.int64),
            "action": np.array([m["action"] for _, m in steps]),
            "reward": np.array([m["reward"] for _, m in steps], float),
            "done": np.array([m["done"] for _, m in steps], bool),
            "log_time": np.array([t for t, _ in steps], np.int64),
        }
        if steps and all(m["q_values"] for _, m in steps):
            out["q_values"] = np.array([m["q_values"] for _, m in steps], float)
        for key in (steps[0][1].get("extra") or {}) if steps else ():   # e.g. the state vector, per step
            vals = [m.get("extra", {}).get(key) for _, m in steps]
            if all(isinstance(v, (int, float, list)) for v in vals):
                out[f"extra/{key}"] = np.array(vals, float)
        for topic, rows in series.items():
            rows.sort(key=lambda x: x[0])
            out[topic] = np.stack([a for _, a in rows])
            out[topic + ".log_time"] = np.array([t for t, _ in rows], np.int64)
        return out
