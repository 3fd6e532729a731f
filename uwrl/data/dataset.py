"""``McapDataset``: a torch ``Dataset`` over uwrl dataset MCAPs with random access by frame.

    ds = McapDataset("data/underwater_small", split="train", mode="triplet")
    sample = ds[0]

The index (:mod:`uwrl.data.index`) maps each frame to its file, the chunks holding its messages
and its log time; reading a frame decompresses those chunks (a small LRU cache keeps the last
few, so neighbouring frames of a triplet cost one read) and decodes the frame's messages.

Modes
    * ``frame``: every frame;
    * ``triplet``: frames with both neighbours t-gap and t+gap in their sequence (``gap`` frames,
      default 1; adds ``rgb_prev``, ``rgb_next``, ``pose_prev``, ``pose_next``);
    * ``stereo``: every frame with its right image (adds ``rgb_right``).

Sample (a dict; tensors are float32 unless noted)
    ``rgb`` (3, H, W) in [0, 1]: the left underwater image (``image="clean"``: the clean render),
    ``rgb_clean`` (3, H, W), ``depth`` / ``range`` (1, H, W) metres (``no_hit`` where nothing was
    hit, default +inf: mask with ``hit``), ``transmission`` (1, H, W) of the reference channel
    (0 where nothing was hit), ``hit`` (1, H, W) bool, ``K`` (3, 3), ``baseline`` () metres,
    ``pose`` (4, 4) left camera (optical, OpenCV axes) -> world NED, ``vehicle_pose`` (7,) NED
    position + quaternion xyzw body FRD -> NED, ``action`` (3,) the command held after the frame
    (surge m/s, yaw rate rad/s, heave rate m/s), ``beta`` / ``veiling_light`` (3,) of the frame's
    water, and plain ``water`` (str), ``water_index`` (int, into ``ds.waters``), ``split``,
    ``scene``, ``sequence``, ``frame``, ``time`` (s).

    A quadrotor dataset (one camera, no water; :mod:`uwrl.data.quadrotor`) has ``rgb`` (its
    render), ``depth``, ``hit``, ``K``, ``baseline`` 0, ``pose``, ``vehicle_pose``, ``action`` (7,)
    the noisy waypoint flown after the frame, ``label`` (7,) the expert's waypoint (forward, right,
    down m in the yaw frame + unit quaternion xyzw of the relative yaw), ``clearance`` () m and the
    plain keys less the water's: a topic or field a file lacks is no key of its samples.

A damaged scene file (cut short, a chunk failing its CRC, not the manifest's bytes or frames:
:mod:`uwrl.data.integrity`) is refused with a one-line :class:`~uwrl.data.record.DatasetError`
naming the file and the command that re-records it; ``on_damaged="skip"`` leaves such files (and
missing ones) out instead, with a line on stderr naming each and the frames lost (printed, not
``warnings.warn``: the entry points silence warnings). A missing path, a file that is not an MCAP
or an MCAP that is not a uwrl dataset is a one-line DatasetError naming the fix.
"""
from __future__ import annotations

import json
import os
import sys
from collections import OrderedDict
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import torch
from torch.utils.data import Dataset

from . import format as F
from .index import dataset_files, read_chunk
from .integrity import assess
from .record import DatasetError, ensure_dataset, repair_command
from .settings import SPLIT_NAMES

__all__ = ["McapDataset", "open_dataset", "MODES"]

MODES = ("frame", "triplet", "stereo")
ON_DAMAGED = ("error", "skip")


def _rgb(a: np.ndarray) -> torch.Tensor:
    """(H, W, 3) uint8 -> (3, H, W) float32 in [0, 1] (in NumPy: torch's small ops cost ~100x more here)."""
    out = a.transpose(2, 0, 1).astype(np.float32)
    out *= np.float32(1.0 / 255.0)
    return torch.from_numpy(out)


def _pose44(position, quat) -> np.ndarray:
    from uwrl.sim.frames import quat_to_rotmat

    T = np.eye(4)
    T[:3, :3] = quat_to_rotmat(np.asarray(quat, np.float64))
    T[:3, 3] = position
    return T


def _resolve(source, missing_ok: bool = False) -> tuple[Path, list[Path]]:
    """(root for the index, MCAP files) from a dataset directory, one file, or a list of files."""
    if isinstance(source, (str, os.PathLike)):
        p = Path(source)
        if p.is_dir():
            return p, dataset_files(p, missing_ok=missing_ok)
        if not p.exists():
            raise DatasetError(f"{p}: no such dataset file or directory "
                               f"(fix: make dataset DATASET={p.stem if p.suffix else p.name}, or check the path)")
        return p.parent, [p]
    files = [Path(s) for s in source]
    if not files:
        raise DatasetError("McapDataset: no files given (fix: pass data/<name>/ or a list of its .mcap files)")
    for p in files:
        if not p.is_file():
            raise DatasetError(f"{p}: no such dataset file (fix: make dataset DATASET=<name>, or check the path)")
    root = Path(os.path.commonpath([str(p.resolve().parent) for p in files]))
    return root, [p.resolve() for p in files]


class McapDataset(Dataset):
    """Frames, triplets or stereo pairs of a uwrl dataset (see the module docstring)."""

    def __init__(self, source: str | Path | Iterable[str | Path], split: str | None = None, mode: str = "frame",
                 waters: Iterable[str] | None = None, image: str = "underwater", no_hit: float = float("inf"),
                 chunk_cache: int = 8, gap: int = 1, on_damaged: str = "error"):
        if on_damaged not in ON_DAMAGED:
            raise DatasetError(f"McapDataset: on_damaged must be error or skip (got {on_damaged!r}) (fix: on_damaged=error)")
        if mode not in MODES:
            raise DatasetError(f"McapDataset: mode must be one of {', '.join(MODES)} (got {mode!r}) (fix: mode=frame)")
        if split is not None and split not in SPLIT_NAMES:
            raise DatasetError(f"McapDataset: split must be one of {', '.join(SPLIT_NAMES)} or None (got {split!r})")
        if image not in ("underwater", "clean"):
            raise DatasetError(f"McapDataset: image must be underwater or clean (got {image!r})")
        if image == "clean" and mode == "stereo":
            raise DatasetError("McapDataset: the right camera is recorded underwater only (fix: image=underwater for "
                               "mode=stereo)")
        self.mode, self.split, self.image, self.no_hit = mode, split, image, float(no_hit)
        self.root, paths = _resolve(source, missing_ok=on_damaged == "skip")
        entries, self.damaged, self.rebuilt = assess(self.root, paths)
        self._fix = fix = (f"{repair_command(self.root)} re-records it" if (self.root / "manifest.json").is_file()
               else "record it again, e.g. make dataset DATASET=<name>")
        if self.damaged and on_damaged == "error":
            dmg, more = self.damaged[0], len(self.damaged) - 1
            raise DatasetError(f"{dmg}" + (f" and {more} more" if more else "")
                               + f" (fix: {fix}, or McapDataset(..., on_damaged='skip') leaves {'them' if more else 'it'} out)")
        for dmg in self.damaged:
            print(f"uwrl: {dmg}; skipped: {dmg.frames_lost} frames lost "
                  f"(fix: {fix})", file=sys.stderr, flush=True)
        if not entries:
            raise DatasetError(f"{self.root}: every scene file is damaged or missing (fix: {fix})")
        self.paths = [self.root / rel for rel in entries]
        self.entries = list(entries.values())
        self._meta = []
        names: list[str] = []
        coeffs: dict[str, dict] = {}
        for e in self.entries:
            m = e["meta"]
            ws = json.loads(m.get("waters", "{}"))              # a backend without water records none
            coeffs.update(ws)
            names += [w for w in ws if w not in names]
            self._meta.append({"K": np.array(json.loads(m["K"]), np.float32), "baseline": float(m.get("baseline", 0.0)),
                               "width": int(m["width"]), "height": int(m["height"]), "split": m["split"],
                               "channels": {int(k): tuple(v) for k, v in e["channels"].items()}})
        self.topics = set.intersection(*({t for t, _ in m["channels"].values()} for m in self._meta))
        for want_topic, what in ((F.IMAGE_CLEAN if image == "clean" else None, "image=clean needs the clean render"),
                                 (F.IMAGE_RIGHT if mode == "stereo" else None, "mode=stereo needs the right camera")):
            if want_topic is not None and want_topic not in self.topics:
                raise DatasetError(f"McapDataset: {what} ({want_topic}), which {self.root} does not record "
                                   f"(fix: image=underwater / mode=frame or triplet for a one-camera dataset)")
        sizes = {(m["width"], m["height"]) for m in self._meta}
        if len(sizes) > 1:
            raise DatasetError(f"{self.root}: files of different image sizes {sorted(sizes)} (fix: one dataset per McapDataset)")
        self.waters = names
        self._water = {w: (torch.tensor(coeffs[w]["beta"], dtype=torch.float32),
                           torch.tensor(coeffs[w]["veiling_light"], dtype=torch.float32)) for w in names}
        want = None if waters is None else set(waters)
        if want is not None and want - set(names):
            raise DatasetError(f"McapDataset: water(s) {', '.join(sorted(want - set(names)))} not in {self.root} "
                               f"(have: {', '.join(names)})")
        # every frame of the selected split(s); neighbours looked up by (file, sequence, frame)
        self._all: dict[tuple[int, int, int], dict] = {}
        items = []
        for fid, e in enumerate(self.entries):
            for fr in e["frames"]:
                self._all[(fid, fr["sequence"], fr["frame"])] = fr
                if (split is None or fr["split"] == split) and (want is None or fr.get("water") in want):
                    items.append((fid, fr))
        if int(gap) != gap or gap < 1:
            raise DatasetError(f"McapDataset: gap must be an integer >= 1 frames (got {gap!r}) (fix: gap=1)")
        self.gap = int(gap)
        if mode == "triplet":
            items = [(fid, fr) for fid, fr in items if (fid, fr["sequence"], fr["frame"] - self.gap) in self._all
                     and (fid, fr["sequence"], fr["frame"] + self.gap) in self._all]
        if not items:
            raise DatasetError(f"{self.root}: no {mode} samples" + (f" in split {split}" if split else "")
                               + (f" with water {sorted(want)}" if want else "")
                               + " (fix: check the split / waters, or record a dataset that has them)")
        self.items = items
        self.height, self.width = self._meta[0]["height"], self._meta[0]["width"]
        self.K = torch.from_numpy(self._meta[0]["K"])
        self.baseline = self._meta[0]["baseline"]
        self._cache_size = max(1, int(chunk_cache))
        self._handles: dict[int, Any] = {}
        self._cache: OrderedDict = OrderedDict()
        self._pid = os.getpid()

    # ----------------------------------------------------------------- plumbing
    def __len__(self) -> int:
        return len(self.items)

    def __getstate__(self):          # DataLoader workers: no open files / cached chunks in the pickle
        d = dict(self.__dict__)
        d["_handles"], d["_cache"] = {}, OrderedDict()
        return d

    def close(self) -> None:
        for f in self._handles.values():
            f.close()
        self._handles.clear()
        self._cache.clear()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    def _file(self, fid: int):
        if self._pid != os.getpid():             # a forked worker: its own handles
            self._handles, self._cache, self._pid = {}, OrderedDict(), os.getpid()
        f = self._handles.get(fid)
        if f is None:
            f = self._handles[fid] = open(self.paths[fid], "rb")
        return f

    def _chunk(self, fid: int, ci: int) -> dict[int, dict[str, tuple[str, bytes]]]:
        key = (fid, ci)
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        from mcap.records import Message

        off, length = self.entries[fid]["chunks"][ci]
        try:
            records = read_chunk(self._file(fid), off, length)
        except Exception as e:
            raise DatasetError(f"{self.paths[fid]}: chunk at byte {off} unreadable ({type(e).__name__}); the file changed "
                               f"after it was opened (fix: {self._fix}; then open the dataset again)") from None
        channels = self._meta[fid]["channels"]
        out: dict[int, dict[str, tuple[str, bytes]]] = {}
        for r in records:
            if isinstance(r, Message):
                topic, schema = channels[r.channel_id]
                out.setdefault(r.log_time, {})[topic] = (schema, r.data)
        self._cache[key] = out
        while len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return out

    def _messages(self, fid: int, fr: dict) -> dict[str, Any]:
        from uwrl.recording import topics as T

        raw: dict[str, tuple[str, bytes]] = {}
        for ci in fr["chunks"]:
            raw.update(self._chunk(fid, ci).get(fr["t"], {}))
        return {topic: (T.PROTOBUF[schema].FromString(data) if schema in T.PROTOBUF else json.loads(data))
                for topic, (schema, data) in raw.items()}

    # ----------------------------------------------------------------- samples
    def _image(self, msg) -> np.ndarray:
        from uwrl.recording.reader import decode_image

        return decode_image(msg)

    def _pose(self, msgs) -> torch.Tensor:
        p = msgs[F.CAMERA_POSE].pose
        return torch.from_numpy(_pose44([p.position.x, p.position.y, p.position.z],
                                        [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w])).float()

    def _rgb_of(self, msgs) -> torch.Tensor:
        return _rgb(self._image(msgs[F.IMAGE if self.image == "underwater" else F.IMAGE_CLEAN]))

    def frame_info(self, i: int) -> dict:
        """The index row of sample i (split, scene_seed, sequence, frame, water, command, ...)."""
        return self.items[i][1]

    def __getitem__(self, i: int) -> dict[str, Any]:
        if not -len(self) <= i < len(self):
            raise IndexError(f"sample {i} of {len(self)}")
        fid, fr = self.items[i]
        m = self._messages(fid, fr)
        depth = F.decode_distance(self._image(m[F.DEPTH]))
        hit = np.isfinite(depth)
        if self.no_hit != float("inf"):
            depth[~hit] = self.no_hit
        vp = m[F.VEHICLE_POSE].pose
        out = {
            "rgb": self._rgb_of(m),
            "depth": torch.from_numpy(depth)[None],
            "hit": torch.from_numpy(hit)[None],
            "K": torch.from_numpy(self._meta[fid]["K"].copy()),
            "baseline": torch.tensor(self._meta[fid]["baseline"], dtype=torch.float32),
            "pose": self._pose(m),
            "vehicle_pose": torch.tensor([vp.position.x, vp.position.y, vp.position.z, vp.orientation.x,
                                          vp.orientation.y, vp.orientation.z, vp.orientation.w], dtype=torch.float32),
            "action": torch.tensor(fr["command"], dtype=torch.float32),
            "split": fr["split"], "scene": int(fr["scene_seed"]), "sequence": int(fr["sequence"]),
            "frame": int(fr["frame"]), "time": float(fr["time_s"]),
        }
        if F.IMAGE_CLEAN in m:
            out["rgb_clean"] = _rgb(self._image(m[F.IMAGE_CLEAN]))
        if F.RANGE in m:
            rng = F.decode_distance(self._image(m[F.RANGE]))
            if self.no_hit != float("inf"):
                rng[~hit] = self.no_hit
            out["range"] = torch.from_numpy(rng)[None]
        if F.TRANSMISSION in m:
            out["transmission"] = torch.from_numpy(F.decode_transmission(self._image(m[F.TRANSMISSION])))[None]
        if "water" in fr:
            beta, A = self._water[fr["water"]]
            out.update({"beta": beta.clone(), "veiling_light": A.clone(), "water": fr["water"],
                        "water_index": self.waters.index(fr["water"])})
        for key in ("label", "clearance"):              # a backend's per-frame targets
            if key in fr:
                out[key] = torch.tensor(fr[key], dtype=torch.float32)
        if self.mode == "stereo":
            out["rgb_right"] = _rgb(self._image(m[F.IMAGE_RIGHT]))
        elif self.mode == "triplet":
            for key, step in (("prev", -self.gap), ("next", self.gap)):
                nb = self._all[(fid, fr["sequence"], fr["frame"] + step)]
                mn = self._messages(fid, nb)
                out[f"rgb_{key}"] = self._rgb_of(mn)
                out[f"pose_{key}"] = self._pose(mn)
        return out


def open_dataset(cfg: Any, split: str | None = None, mode: str = "frame", root: str | Path | None = None,
                 **kw) -> McapDataset:
    """The config's dataset (recorded first when missing, see :func:`ensure_dataset`) as a McapDataset."""
    return McapDataset(ensure_dataset(cfg, root=root), split=split, mode=mode, **kw)
