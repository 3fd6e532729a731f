"""What a perception dataset is (``conf/dataset/<name>.yaml``, the ``dataset`` config group).

A dataset is recorded from a simulator under a scripted exploration policy into
``data/<name>/<split>/scene_<seed>.mcap`` (see :mod:`uwrl.data.record`). Every setting here is
checked once, with a one-line error naming the key and the fix; the recorded manifest keeps the
resolved settings, and an experiment whose settings differ from the manifest's fails instead of
silently training on other data.

Splits are by scene seed (DESIGN.md §7, :mod:`uwrl.splits`): the ``train_scenes`` train scenes are
``split_seed("train", scene_offset + i)``, likewise val and test, so every method is scored on
the same test scenes (and on the same scenes the RL experiments evaluate on).
"""
from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Mapping

__all__ = ["DatasetSettings", "WanderPolicyConfig", "SPLIT_NAMES", "settings_from"]

SPLIT_NAMES = ("train", "val", "test")
IMAGE_ENCODINGS = ("png", "jpeg", "raw")
DISTANCE_ENCODINGS = ("png16", "raw32")


def _need(cond: bool, msg: str) -> None:
    if not cond:
        raise ValueError(f"dataset: {msg}")


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclass
class WanderPolicyConfig:
    """The scripted exploration policy (``uwrl.data.policy.WanderPolicy``), acting at the frame rate.

    ``wander``: cruise at ``cruise_speed`` with a smooth random walk of the yaw rate (an
    Ornstein-Uhlenbeck process: std ``yaw_noise``, correlation time ``yaw_tau``) and of the heave
    rate (``heave_noise``, ``heave_tau``); obstacles are avoided with the ground-truth depth of the
    left camera (free distance = 10th percentile of the depth in the left / centre / right thirds
    of the rows around the horizon): below ``turn_distance`` ahead it slows to ``turn_speed`` and
    turns at ``max_yaw_rate`` toward the freer side until ``clear_distance`` is free ahead; a
    left/right imbalance adds ``avoid_gain`` x (right - left) / (right + left) to the yaw rate; more
    than ``boundary_margin`` past the field's inner edge it steers back toward the centre.
    """

    kind: str = "wander"
    cruise_speed: float = 0.5         # m/s
    turn_speed: float = 0.1           # m/s while turning away from an obstacle
    max_yaw_rate: float = 0.6         # rad/s (body FRD r, + = starboard)
    yaw_noise: float = 0.2            # rad/s, stationary std of the yaw-rate walk
    yaw_tau: float = 2.0              # s
    heave_noise: float = 0.08         # m/s, stationary std of the heave-rate walk (NED, + = down)
    heave_tau: float = 3.0            # s
    turn_distance: float = 2.0        # m free ahead below which it turns away
    clear_distance: float = 3.5       # m free ahead above which it cruises again
    avoid_gain: float = 0.3           # rad/s at full left/right imbalance
    boundary_margin: float = 3.0      # m inside the field's edge before it steers back to the centre
    depth_margin: float = 0.5         # m: the depth reference stays this far inside the scene's band
    start_clearance: float = 1.5      # m: a sequence starts this far from every obstacle footprint

    def check(self) -> None:
        _need(self.kind == "wander", f"policy.kind must be wander (got {self.kind!r}) (fix: policy.kind=wander)")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "kind":
                continue
            _need(_num(v) and v >= 0, f"policy.{f.name} must be a finite number >= 0 (got {v!r}) "
                                      f"(fix: e.g. policy.{f.name}={getattr(WanderPolicyConfig, f.name)})")
        _need(self.cruise_speed > 0 and self.yaw_tau > 0 and self.heave_tau > 0,
              "policy.cruise_speed, yaw_tau and heave_tau must be > 0 (fix: e.g. the defaults 0.5, 2.0, 3.0)")
        _need(self.turn_distance < self.clear_distance,
              f"policy.turn_distance ({self.turn_distance}) must be < policy.clear_distance ({self.clear_distance}) "
              f"(fix: e.g. 2.0 and 3.5 m)")


@dataclass
class DatasetSettings:
    """One dataset preset. Sizes: scenes per split x ``sequences_per_scene`` x ``frames_per_sequence``."""

    name: str = "tiny"                    # the directory data/<name>/ (not part of the content)
    simulator: str = "underwater"         # backend (sim=<name>) whose DATASETS entry records the scenes
    sim: dict[str, Any] = field(default_factory=dict)   # that backend's settings over its defaults
                                                        # (camera size / fov, scene, rates, optics, vehicle)
    water_types: list[str] = field(default_factory=lambda: ["coastal_1C"])   # conf/water/ presets, cycled
                                                        # over the sequences of each split
    train_scenes: int = 2
    val_scenes: int = 1
    test_scenes: int = 1
    scene_offset: int = 0                 # first scene = split_seed(split, scene_offset)
    sequences_per_scene: int = 2          # each from its own collision-free start pose
    frames_per_sequence: int = 4          # T >= 3 (triplets t-1, t, t+1)
    rate_hz: float = 5.0                  # frames per second of sim time (divides the sim's control_hz)
    warmup_s: float = 1.0                 # s of the policy before the first recorded frame (underway)
    baseline: float = 0.12                # m, stereo: the right camera sits this far along body +y (starboard)
    seed: int = 0                         # policy / start-pose randomness (the scenes come from their seeds)
    image_encoding: str = "png"           # RGB: png (lossless) | jpeg | raw
    distance_encoding: str = "png16"      # depth/range: png16 = 16-bit PNG in mm (0 = nothing hit),
                                          # transmission x 65535; raw32 = float32 (inf = nothing hit)
    chunk_kb: int = 1024                  # MCAP chunk size (uncompressed): the unit of random access
    min_depth: float = 0.1                # m: depth metrics score gt in (min_depth, max_depth)
    max_depth: float = 20.0               # m: the cap, reported beside every depth figure
    policy: WanderPolicyConfig = field(default_factory=WanderPolicyConfig)

    def __post_init__(self) -> None:
        if isinstance(self.policy, Mapping):
            extra = sorted(set(self.policy) - {f.name for f in fields(WanderPolicyConfig)})
            _need(not extra, f"unknown key(s) {', '.join('policy.' + k for k in extra)} "
                             f"(fix: use {', '.join(f.name for f in fields(WanderPolicyConfig))})")
            self.policy = WanderPolicyConfig(**dict(self.policy))
        self.sim = dict(self.sim or {})
        self.water_types = [str(w) for w in self.water_types]
        self.check()

    # ------------------------------------------------------------------ checks
    def check(self) -> None:
        _need(isinstance(self.name, str) and re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", self.name or "") is not None,
              f"name must be a plain directory name (got {self.name!r}) (fix: letters, digits, _ . -)")
        _need(isinstance(self.simulator, str) and bool(self.simulator),
              f"simulator must name a backend that records datasets (got {self.simulator!r}) (fix: simulator=underwater)")
        for k in ("train_scenes", "val_scenes", "test_scenes", "scene_offset", "seed"):
            v = getattr(self, k)
            _need(isinstance(v, int) and not isinstance(v, bool) and v >= 0, f"{k} must be an integer >= 0 (got {v!r})")
        _need(self.train_scenes + self.val_scenes + self.test_scenes >= 1,
              "needs at least one scene (fix: train_scenes=1 or more)")
        from uwrl.splits import SPLITS

        for split in SPLIT_NAMES:
            lo, hi = SPLITS[split]
            n = getattr(self, f"{split}_scenes")
            _need(self.scene_offset + n <= hi - lo, f"scene_offset + {split}_scenes = {self.scene_offset + n} exceeds "
                                                     f"the {hi - lo} seeds of the {split} split (fix: fewer scenes)")
        for k in ("sequences_per_scene", "frames_per_sequence", "chunk_kb"):
            v = getattr(self, k)
            _need(isinstance(v, int) and not isinstance(v, bool) and v >= 1, f"{k} must be an integer >= 1 (got {v!r})")
        _need(self.frames_per_sequence >= 3, f"frames_per_sequence must be >= 3 for triplets (got {self.frames_per_sequence}) "
                                             f"(fix: frames_per_sequence=3 or more)")
        _need(_num(self.rate_hz) and self.rate_hz > 0, f"rate_hz must be > 0 frames/s (got {self.rate_hz!r})")
        _need(_num(self.warmup_s) and self.warmup_s >= 0, f"warmup_s must be >= 0 s (got {self.warmup_s!r})")
        _need(_num(self.baseline) and self.baseline > 0, f"baseline must be > 0 m (got {self.baseline!r}) (fix: e.g. baseline=0.12)")
        _need(self.image_encoding in IMAGE_ENCODINGS, f"image_encoding must be one of {', '.join(IMAGE_ENCODINGS)} "
                                                      f"(got {self.image_encoding!r}) (fix: image_encoding=png)")
        _need(self.distance_encoding in DISTANCE_ENCODINGS, f"distance_encoding must be one of {', '.join(DISTANCE_ENCODINGS)} "
                                                            f"(got {self.distance_encoding!r}) (fix: distance_encoding=png16)")
        _need(_num(self.min_depth) and _num(self.max_depth) and 0 <= self.min_depth < self.max_depth,
              f"need 0 <= min_depth < max_depth metres (got {self.min_depth!r}, {self.max_depth!r}) (fix: e.g. 0.1 and 20)")
        _need(isinstance(self.water_types, list) and len(self.water_types) >= 1,
              "water_types must list at least one conf/water preset (fix: e.g. water_types=[coastal_1C])")
        _need(len(set(self.water_types)) == len(self.water_types), f"water_types has duplicates ({self.water_types}) "
                                                                   f"(fix: name each preset once)")
        from uwrl.sim.optics import available_waters, load_water

        for w in self.water_types:
            _need(w.endswith((".yaml", ".yml")) or w in available_waters(),
                  f"unknown water type {w!r} in water_types; known: {', '.join(available_waters())} "
                  f"(fix: water_types=[{', '.join(self.water_types[:1] if w != self.water_types[0] else ['coastal_1C'])}, ...] "
                  f"with names from conf/water/)")
            try:
                load_water(w)
            except ValueError as e:
                raise ValueError(f"dataset: water_types: {e}") from None
        if not isinstance(self.policy, WanderPolicyConfig):
            raise ValueError(f"dataset: policy must be a mapping of WanderPolicyConfig fields (got {self.policy!r})")
        self.policy.check()
        cfg = self.sim_config()      # the backend's own checks (camera, rates, scene) run here
        ratio = cfg.control_hz / self.rate_hz
        _need(abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1,
              f"rate_hz={self.rate_hz:g} must divide the sim's control_hz={cfg.control_hz:g} "
              f"(fix: control_hz / n, e.g. {', '.join(f'{cfg.control_hz / n:g}' for n in (1, 2, 4, 5, 10))})")
        far = cfg.camera.far
        _need(self.max_depth <= far, f"max_depth={self.max_depth:g} m exceeds the camera's far plane {far:g} m "
                                     f"(fix: max_depth <= {far:g})")
        _need(self.distance_encoding != "png16" or far * 1000.0 <= 65535,
              f"distance_encoding=png16 stores mm in 16 bits (<= 65.535 m) but the camera's far plane is {far:g} m "
              f"(fix: distance_encoding=raw32 or sim.camera.far <= 65)")
        sc = cfg.scene
        _need(2 * self.policy.depth_margin < sc.z_max - sc.z_min,
              f"policy.depth_margin={self.policy.depth_margin} m leaves no depth inside the scene's band "
              f"[{sc.z_min}, {sc.z_max}] m (fix: policy.depth_margin < {(sc.z_max - sc.z_min) / 2:g})")

    def sim_config(self):
        """The backend's resolved settings (``UnderwaterConfig``) with this dataset's overrides."""
        from uwrl.sim.underwater import UnderwaterConfig

        try:
            return UnderwaterConfig.from_mapping({k: v for k, v in self.sim.items() if k != "seed"})
        except (ValueError, TypeError) as e:
            raise ValueError(f"dataset: sim: {str(e).splitlines()[0]}") from None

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
        settings and the water presets' coefficients (so a changed default or preset shows)."""
        from uwrl.sim.optics import load_water

        d = self.to_dict()
        d.pop("name")
        d["sim_resolved"] = _plain(asdict(self.sim_config()))
        d["waters"] = {w: {"beta": [float(x) for x in load_water(w).beta],
                           "veiling_light": [float(x) for x in load_water(w).veiling_light],
                           **{k: [float(x) for x in getattr(load_water(w), k)] for k in ("beta_B", "K_d", "b")}}
                       for w in self.water_types}
        return _plain(d)


def _plain(x: Any) -> Any:
    """Tuples -> lists, numpy scalars -> Python: the JSON form, so a reloaded manifest compares equal."""
    if isinstance(x, Mapping):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if hasattr(x, "tolist"):
        return x.tolist()
    return x


def settings_from(cfg: Any) -> DatasetSettings:
    """DatasetSettings from a root config (its ``dataset`` node), a dataset node / mapping, or itself."""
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
        if cfg is not None and hasattr(cfg, "train_scenes"):     # the typed object of another schema class
            cfg = {f.name: getattr(cfg, f.name) for f in fields(DatasetSettings)}
        else:
            raise ValueError(f"dataset: expected a dataset config, got {type(cfg).__name__} "
                             f"(fix: dataset=<name>, e.g. dataset=underwater_small)")
    if "dataset" in cfg and "train_scenes" not in cfg:
        cfg = cfg["dataset"]
        if cfg is None:
            raise ValueError("dataset: the config selects no dataset (fix: dataset=<name>, e.g. dataset=underwater_small)")
    known = {f.name for f in fields(DatasetSettings)}
    extra = sorted(set(cfg) - known)
    if extra:
        raise ValueError(f"dataset: unknown key(s) {', '.join(extra)} (fix: use {', '.join(sorted(known))})")
    return DatasetSettings(**dict(cfg))
