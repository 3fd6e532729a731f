"""What a perception dataset is (``conf/dataset/<name>.yaml``, the ``dataset`` config group).

A dataset is recorded from a simulator under a scripted policy into
``data/<name>/<split>/scene_<seed>.mcap`` (see :mod:`uwrl.data.record`). :class:`DatasetSettings`
holds what every backend's dataset has (splits, sizes, rate, seeds, encodings, the depth range);
the backend's ``DATASETS`` entry declares its subclass as the presets' schema, with its rig, its
policy and their checks (``uwrl.data.underwater``, ``uwrl.data.quadrotor``), and
:func:`settings_from` builds the one that ``simulator`` names. Every setting is checked once, with
a one-line error naming the key and the fix; the recorded manifest keeps the resolved settings,
and an experiment whose settings differ from the manifest's fails instead of silently training on
other data.

Splits are by scene seed (DESIGN.md §7, :mod:`uwrl.splits`): the ``train_scenes`` train scenes are
``split_seed("train", scene_offset + i)``, likewise val and test, so every method is scored on
the same test scenes (and on the same scenes the RL experiments evaluate on).
"""
from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, field, fields
from typing import Any, ClassVar, Mapping

__all__ = ["DatasetSettings", "SPLIT_NAMES", "settings_from", "settings_class", "need", "finite"]

SPLIT_NAMES = ("train", "val", "test")
IMAGE_ENCODINGS = ("png", "jpeg", "raw")
DISTANCE_ENCODINGS = ("png16", "raw32")
DEFAULT_SIMULATOR = "underwater"        # a config without ``simulator`` (the first backend that recorded datasets)


def need(cond: bool, msg: str) -> None:
    if not cond:
        raise ValueError(f"dataset: {msg}")


def finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclass
class DatasetSettings:
    """One dataset preset. Sizes: scenes per split x ``sequences_per_scene`` x ``frames_per_sequence``.
    A backend's subclass adds its fields and overrides :meth:`sim_config`, :meth:`camera_config`,
    :meth:`check_backend` and, where its data depend on more than these settings, :meth:`content_config`."""

    name: str = "tiny"                    # the directory data/<name>/ (not part of the content)
    simulator: str = ""                   # backend (sim=<name>) whose DATASETS entry records the scenes
    sim: dict[str, Any] = field(default_factory=dict)   # that backend's settings over its defaults
                                                        # (camera size / fov, scene, rates, vehicle)
    train_scenes: int = 2
    val_scenes: int = 1
    test_scenes: int = 1
    scene_offset: int = 0                 # first scene = split_seed(split, scene_offset)
    sequences_per_scene: int = 2          # each from its own collision-free start pose
    frames_per_sequence: int = 4          # T >= 3 (triplets t-1, t, t+1)
    rate_hz: float = 5.0                  # frames per second of sim time (divides the sim's control_hz)
    warmup_s: float = 1.0                 # s of the policy before the first recorded frame (underway)
    seed: int = 0                         # policy / start-pose randomness (the scenes come from their seeds)
    image_encoding: str = "png"           # RGB: png (lossless) | jpeg | raw
    distance_encoding: str = "png16"      # depth/range: png16 = 16-bit PNG in mm (0 = nothing hit),
                                          # transmission x 65535; raw32 = float32 (inf = nothing hit)
    chunk_kb: int = 1024                  # MCAP chunk size (uncompressed): the unit of random access
    min_depth: float = 0.1                # m: depth metrics score gt in (min_depth, max_depth)
    max_depth: float = 20.0               # m: the cap, reported beside every depth figure

    #: the manifest's one-line description of the policy that flies the recordings
    policy_summary: ClassVar[str] = ""

    def __post_init__(self) -> None:
        self.sim = dict(self.sim or {})
        self.check()

    # ------------------------------------------------------------------ checks
    def check(self) -> None:
        need(isinstance(self.name, str) and re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", self.name or "") is not None,
             f"name must be a plain directory name (got {self.name!r}) (fix: letters, digits, _ . -)")
        need(isinstance(self.simulator, str) and bool(self.simulator),
             f"simulator must name a backend that records datasets (got {self.simulator!r}) (fix: simulator=underwater)")
        for k in ("train_scenes", "val_scenes", "test_scenes", "scene_offset", "seed"):
            v = getattr(self, k)
            need(isinstance(v, int) and not isinstance(v, bool) and v >= 0, f"{k} must be an integer >= 0 (got {v!r})")
        need(self.train_scenes + self.val_scenes + self.test_scenes >= 1,
             "needs at least one scene (fix: train_scenes=1 or more)")
        from uwrl.splits import SPLITS

        for split in SPLIT_NAMES:
            lo, hi = SPLITS[split]
            n = getattr(self, f"{split}_scenes")
            need(self.scene_offset + n <= hi - lo, f"scene_offset + {split}_scenes = {self.scene_offset + n} exceeds "
                                                    f"the {hi - lo} seeds of the {split} split (fix: fewer scenes)")
        for k in ("sequences_per_scene", "frames_per_sequence", "chunk_kb"):
            v = getattr(self, k)
            need(isinstance(v, int) and not isinstance(v, bool) and v >= 1, f"{k} must be an integer >= 1 (got {v!r})")
        need(self.frames_per_sequence >= 3, f"frames_per_sequence must be >= 3 for triplets (got {self.frames_per_sequence}) "
                                            f"(fix: frames_per_sequence=3 or more)")
        need(finite(self.rate_hz) and self.rate_hz > 0, f"rate_hz must be > 0 frames/s (got {self.rate_hz!r})")
        need(finite(self.warmup_s) and self.warmup_s >= 0, f"warmup_s must be >= 0 s (got {self.warmup_s!r})")
        need(self.image_encoding in IMAGE_ENCODINGS, f"image_encoding must be one of {', '.join(IMAGE_ENCODINGS)} "
                                                     f"(got {self.image_encoding!r}) (fix: image_encoding=png)")
        need(self.distance_encoding in DISTANCE_ENCODINGS, f"distance_encoding must be one of {', '.join(DISTANCE_ENCODINGS)} "
                                                           f"(got {self.distance_encoding!r}) (fix: distance_encoding=png16)")
        need(finite(self.min_depth) and finite(self.max_depth) and 0 <= self.min_depth < self.max_depth,
             f"need 0 <= min_depth < max_depth metres (got {self.min_depth!r}, {self.max_depth!r}) (fix: e.g. 0.1 and 20)")
        self.check_backend()
        cfg = self.sim_config()      # the backend's own checks (camera, rates, scene) run here
        ratio = cfg.control_hz / self.rate_hz
        need(abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1,
             f"rate_hz={self.rate_hz:g} must divide the sim's control_hz={cfg.control_hz:g} "
             f"(fix: control_hz / n, e.g. {', '.join(f'{cfg.control_hz / n:g}' for n in (1, 2, 4, 5, 10))})")
        far = self.camera_config().far
        need(self.max_depth <= far, f"max_depth={self.max_depth:g} m exceeds the camera's far plane {far:g} m "
                                    f"(fix: max_depth <= {far:g})")
        need(self.distance_encoding != "png16" or far * 1000.0 <= 65535,
             f"distance_encoding=png16 stores mm in 16 bits (<= 65.535 m) but the camera's far plane is {far:g} m "
             f"(fix: distance_encoding=raw32 or sim.camera.far <= 65)")
        self.check_rig()

    def check_backend(self) -> None:
        """The backend's own settings, before its sim config is built (override)."""

    def check_rig(self) -> None:
        """What needs the resolved sim config (override)."""

    # ------------------------------------------------------------------ the backend
    def sim_config(self):
        """The backend's resolved sim settings with this dataset's overrides (``sim``)."""
        raise NotImplementedError(f"dataset: {type(self).__name__} names no simulator config "
                                  f"(fix: a backend's DATASETS schema overrides sim_config)")

    def camera_config(self):
        """The recorded camera's ``CameraConfig``."""
        return self.sim_config().camera

    def rig(self) -> dict[str, Any]:
        """What the manifest says about the cameras beyond size, K, hfov, near and far (override)."""
        return {}

    # ------------------------------------------------------------------ derived
    @property
    def steps_per_frame(self) -> int:
        return int(round(self.sim_config().control_hz / self.rate_hz))

    def scene_seeds(self, split: str) -> list[int]:
        from uwrl.splits import split_seed

        return [split_seed(split, self.scene_offset + i) for i in range(getattr(self, f"{split}_scenes"))]

    def planned_frames(self) -> dict[str, int]:
        per = self.sequences_per_scene * self.frames_per_sequence
        return {s: getattr(self, f"{s}_scenes") * per for s in SPLIT_NAMES}

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def content_config(self) -> dict[str, Any]:
        """What decides the data: these settings (less the name) with the backend's resolved
        settings (so a changed default shows); a backend adds what else its data depend on."""
        d = self.to_dict()
        d.pop("name")
        d["sim_resolved"] = plain(asdict(self.sim_config()))
        return plain(d)


def plain(x: Any) -> Any:
    """Tuples -> lists, numpy scalars -> Python: the JSON form, so a reloaded manifest compares equal."""
    if isinstance(x, Mapping):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if hasattr(x, "tolist"):
        return x.tolist()
    return x


def settings_class(simulator: str) -> type:
    """The dataset schema of ``simulator`` (its ``DATASETS`` entry, declared by the backend's module:
    uwrl.components imports the built-in ones); an unknown one lists the known."""
    from uwrl.registry import DATASETS

    if simulator not in DATASETS:
        raise ValueError(f"dataset: no dataset recorder for simulator={simulator!r}; backends that record datasets: "
                         f"{', '.join(DATASETS.names()) or '(none imported)'} (fix: dataset.simulator=<one of them>, "
                         f"or import the module that declares it, e.g. uwrl.components)")
    return DATASETS.entry(simulator).schema


def settings_from(cfg: Any) -> DatasetSettings:
    """The simulator's DatasetSettings from a root config (its ``dataset`` node), a dataset node /
    mapping (a manifest's ``config``), or itself."""
    if isinstance(cfg, DatasetSettings):
        return cfg
    try:
        from omegaconf import DictConfig, OmegaConf

        if isinstance(cfg, DictConfig):
            if "dataset" in cfg and "train_scenes" not in cfg:
                cfg = cfg.dataset
            if cfg is None:
                raise ValueError("dataset: the config selects no dataset (fix: dataset=<name>, e.g. dataset=underwater_small)")
            cfg = OmegaConf.to_container(cfg, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    if not isinstance(cfg, Mapping):
        if cfg is not None and hasattr(cfg, "train_scenes") and hasattr(cfg, "simulator"):   # another schema object
            cls = settings_class(getattr(cfg, "simulator") or DEFAULT_SIMULATOR)
            cfg = {f.name: getattr(cfg, f.name) for f in fields(cls) if hasattr(cfg, f.name)}
        else:
            raise ValueError(f"dataset: expected a dataset config, got {type(cfg).__name__} "
                             f"(fix: dataset=<name>, e.g. dataset=underwater_small)")
    if "dataset" in cfg and "train_scenes" not in cfg:
        cfg = cfg["dataset"]
        if cfg is None:
            raise ValueError("dataset: the config selects no dataset (fix: dataset=<name>, e.g. dataset=underwater_small)")
    cfg = dict(cfg)
    cfg["simulator"] = cfg.get("simulator") or DEFAULT_SIMULATOR
    cls = settings_class(cfg["simulator"])
    known = {f.name for f in fields(cls)}
    extra = sorted(set(cfg) - known)
    if extra:
        raise ValueError(f"dataset: unknown key(s) {', '.join(extra)} for simulator={cfg['simulator']} "
                         f"(fix: use {', '.join(sorted(known))})")
    return cls(**cfg)
