"""The quadrotor backend's part of the dataset recorder (uwrl.data.record is the rest: splits, scenes,
manifest, index): the waypoint dataset of seed 003 (issue 16 §4), its labels from the privileged map
expert (:mod:`uwrl.algos.quad_expert`).

Per sequence the drone starts at rest ``altitude`` up, at a seeded position at least
``start_clearance`` from every footprint and ``edge_margin`` inside the field, heading north
+-``start_yaw_deg``, far enough south that ``warmup_s`` plus ``frames_per_sequence`` frames of flight
at ``speed`` stay short of the north line. At every frame (``rate_hz``, 8 Hz: every 6th 48 Hz control
step) the expert gives its label from the drone's true pose: the path point ``expert.lookahead``
(1.5 m, 1 s) ahead in the yaw frame (forward, right, down, m) and the path's heading there relative
to the present yaw as a unit quaternion (x, y, z, w). The drone flies the label plus a setpoint noise
(DART, Laskey et al. 2017): an Ornstein-Uhlenbeck process in the world frame, stationary std
``noise_std`` per axis and correlation time ``noise_tau``, added to the waypoint and held as the
waypoint task's position carrot (``quad_waypoint``'s controller, speed cap ``speed``) for one frame
period; where the drone, the noisy waypoint or the point halfway to it is nearer than
``noise_clearance`` to a footprint, the noise is scaled down by that clearance / ``noise_clearance``
(the expert's path passes trunks 0.25 m off, well inside the noise's reach). So
the drone leaves the expert's path and the labels of the frames it visits off the path
are the expert's corrections; the label is always the clean expert's, the flown waypoint is the
frame's ``command``.

A frame is the camera's RGB render and planar depth (nothing hit = 0 in png16), its calibration and
pose, the vehicle pose and ``/uwrl/frame``: split, scene_seed, sequence, frame, time_s, ``label``
(7), ``command`` (7, the waypoint flown after the frame), ``clearance`` (m, the horizontal gap
between the collision cylinder and the nearest footprint), ``noise_gate`` (the noise's scale),
``velocity`` (NED m/s) and ``collision``. A contact, leaving the field or reaching the north line ends the sequence (counted
as a collision in the manifest in the first case).
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, ClassVar, Mapping, Optional

import numpy as np

from uwrl.algos.quad_expert import QuadExpert, QuadExpertConfig
from uwrl.envs.quad_flight import QuadFlightBatch, QuadWaypointSettings
from uwrl.registry import DATASETS, SIMS

from . import format as F
from .format import DatasetError
from .settings import DatasetSettings, finite, need, plain, settings_from

__all__ = ["QuadDatasetSettings", "record_quad_scene", "REQUIRED"]

#: the topics of a quadrotor frame (one camera, no water)
REQUIRED = (F.IMAGE, F.DEPTH, F.VEHICLE_POSE, F.CAMERA_POSE, F.FRAME)


@dataclass
class QuadDatasetSettings(DatasetSettings):
    """A quadrotor dataset preset (``simulator: quadrotor``): the expert, its flight and its noise."""

    simulator: str = "quadrotor"
    rate_hz: float = 8.0                  # frames/s: every 6th step of the 48 Hz controller (issue 16 §4)
    max_depth: float = 20.0               # m, the camera's far plane (issue 16 §1)
    altitude: float = 1.5                 # m, flown 1.5 m up (issue 16 §4)
    speed: float = 1.5                    # m/s, the position carrot's speed cap (issue 16 §4)
    noise_std: float = 0.3                # m, stationary std per axis of the setpoint noise (issue 16 §4, DART)
    noise_tau: float = 1.0                # s, its correlation time (estimate: the label's 1 s horizon, so a
                                          # deviation lasts about as long as the expert takes to correct it)
    noise_clearance: float = 0.6          # m: closer to a footprint the noise is scaled by clearance / this
                                          # (estimate: 2 noise_std, so a deviation reaches a surface only past
                                          # 2 sigma; ungated, 4 of 8 forest sequences hit a trunk); 0 = ungated
                                          # (noise_gate)
    start_clearance: float = 0.5          # m, a start's cylinder gap to every footprint (estimate: clear of
                                          # the expert's 0.31 m inflation and its 0.07 m grid bound)
    edge_margin: float = 1.0              # m, a start lies this far inside the field's east/west edges
    start_yaw_deg: float = 30.0           # deg, start heading uniform in +-start_yaw_deg from north (as the tasks)
    expert: QuadExpertConfig = field(default_factory=QuadExpertConfig)
    water_types: Optional[list[str]] = None   # refused: the underwater recorder's setting, no water here

    policy_summary: ClassVar[str] = ("quad_expert (wavefront on footprints inflated by expert.inflation) flown with "
                                     "Ornstein-Uhlenbeck setpoint noise (DART); label = the clean expert's waypoint "
                                     "(uwrl.data.quadrotor)")

    def __post_init__(self) -> None:
        if isinstance(self.expert, Mapping):
            extra = sorted(set(self.expert) - {f.name for f in fields(QuadExpertConfig)})
            need(not extra, f"unknown key(s) {', '.join('expert.' + k for k in extra)} "
                            f"(fix: use {', '.join(f.name for f in fields(QuadExpertConfig))})")
            try:
                self.expert = QuadExpertConfig(**dict(self.expert))
            except ValueError as e:
                raise ValueError(f"dataset: expert: {str(e).splitlines()[0]}") from None
        super().__post_init__()

    def check_backend(self) -> None:
        need(self.water_types is None,
             f"water_types={self.water_types} is an underwater dataset setting; the quadrotor records no water "
             f"(fix: drop dataset.water_types)")
        for k in ("altitude", "speed", "noise_tau"):
            v = getattr(self, k)
            need(finite(v) and v > 0, f"{k} must be a finite number > 0 (got {v!r}) "
                                      f"(fix: e.g. {k}={getattr(QuadDatasetSettings, k)})")
        for k in ("noise_std", "noise_clearance", "start_clearance", "edge_margin"):
            v = getattr(self, k)
            need(finite(v) and v >= 0, f"{k} must be a finite number >= 0 (got {v!r}) "
                                       f"(fix: e.g. {k}={getattr(QuadDatasetSettings, k)})")
        need(finite(self.start_yaw_deg) and 0 <= self.start_yaw_deg < 90,
             f"start_yaw_deg must be in [0, 90) deg (got {self.start_yaw_deg!r}) (fix: e.g. start_yaw_deg=30)")
        need(isinstance(self.expert, QuadExpertConfig), f"expert must be a mapping of QuadExpertConfig fields "
                                                        f"(got {self.expert!r})")

    def check_rig(self) -> None:
        from uwrl.sim.quad_scenes import QuadSceneConfig

        try:
            sc = QuadSceneConfig.from_mapping(self.sim_config().scene)
        except (ValueError, TypeError) as e:
            raise ValueError(f"dataset: sim.scene: {str(e).splitlines()[0]}") from None
        need(self.sim_config().renderer == "pybullet", "sim.renderer=raycast draws no RGB, which the dataset records "
                                                        "(fix: sim.renderer=pybullet)")
        corridor = 2 * self.expert.inflation
        need(sc.min_gap >= corridor,
             f"sim.scene.min_gap={sc.min_gap:g} m is narrower than the expert's corridor 2 x expert.inflation = "
             f"{corridor:g} m: the expert could find no way through (fix: sim.scene.min_gap >= {corridor:g})")
        need(2 * self.edge_margin < sc.width, f"edge_margin={self.edge_margin:g} m leaves no start across the "
                                              f"{sc.width:g} m wide field (fix: edge_margin < {sc.width / 2:g})")
        try:
            self.task_settings()
        except ValueError as e:
            raise ValueError(f"dataset: {str(e).splitlines()[0]}") from None

    # ------------------------------------------------------------------ the backend
    def sim_config(self):
        """The backend's resolved settings (``QuadrotorConfig``) with this dataset's overrides."""
        from uwrl.sim.quadrotor import QuadrotorConfig

        try:
            return QuadrotorConfig.from_mapping({k: v for k, v in self.sim.items() if k != "seed"})
        except (ValueError, TypeError) as e:
            raise ValueError(f"dataset: sim: {str(e).splitlines()[0]}") from None

    def camera_config(self):
        from uwrl.sim.quadrotor import camera_config

        try:
            return camera_config(self.sim_config())
        except (ValueError, TypeError) as e:
            raise ValueError(f"dataset: sim: {str(e).splitlines()[0]}") from None

    def task_settings(self) -> QuadWaypointSettings:
        """The waypoint task's settings the recording flies under: one waypoint per frame (the starts
        are the recorder's, :func:`sample_start`)."""
        return QuadWaypointSettings(policy_hz=self.rate_hz, altitude=self.altitude, speed_max=self.speed,
                                    start_east=0.0, start_yaw_deg=self.start_yaw_deg)

    def rig(self) -> dict[str, Any]:
        return {"airframe": self.sim_config().airframe,
                "mount_position_frd": [float(v) for v in self.camera_config().mount_position]}

    def content_config(self) -> dict[str, Any]:
        """The neutral content plus the airframe's numbers and the controller's gains (a changed
        airframe file or default gain shows)."""
        from uwrl.sim.quadrotor import load_airframe

        cfg = self.sim_config()
        d = super().content_config()
        d["airframe_resolved"] = plain(asdict(load_airframe(cfg.airframe, cfg.airframe_overrides or None)))
        d["controller_resolved"] = plain(asdict(self.task_settings().controller))
        return plain(d)

    @property
    def flight_length(self) -> float:
        """m of flight in a sequence, warm-up included (at ``speed``)."""
        frames = int(round(self.warmup_s * self.rate_hz)) + self.frames_per_sequence
        return frames / self.rate_hz * self.speed


class _RecordingFlight(QuadFlightBatch):
    """The waypoint task's core as the recorder flies it: a sequence starts where the recorder
    places it, and the core renders no observation (the recorder's own render is the frame)."""

    def _render(self, i: int) -> None:
        pass

    def place(self, position, yaw: float) -> None:
        """Env 0 at rest at ``position`` (m NED) heading ``yaw`` (rad), in the present scene."""
        self.sims[0].reset(position=np.asarray(position, np.float64), yaw=float(yaw))
        self._read(0)
        self.start[0], self.start_yaw[0] = self.pos[0], float(yaw)
        self.resets[0] += 1                         # the expert plans afresh
        self.controller.reset()
        self.steps[:] = 0
        self.path_length[:] = self.free_distance[:] = 0.0
        self.collided[:] = False
        self.min_clearance = self.clearance()


def sample_start(core: _RecordingFlight, rng: np.random.Generator, s: QuadDatasetSettings) -> tuple[np.ndarray, float]:
    """A seeded start (position NED m, yaw rad); see the module docstring."""
    sc = core.scene_config
    north_hi = max(0.0, float(sc.length) - s.flight_length - 1.0)
    east_hi = 0.5 * float(sc.width) - s.edge_margin
    for _ in range(500):
        p = np.array([rng.uniform(0.0, north_hi), rng.uniform(-east_hi, east_hi), -s.altitude])
        if core.clearance(np.tile(p, (core.n, 1)))[0] >= s.start_clearance:
            return p, math.radians(rng.uniform(-s.start_yaw_deg, s.start_yaw_deg))
    raise DatasetError(f"dataset: no start {s.start_clearance:g} m clear of every footprint south of north "
                       f"{north_hi:g} m in scene {core.scene_seeds[0]} after 500 tries (fix: lower "
                       f"dataset.start_clearance or fewer obstacles in dataset.sim.scene)")


def noisy_waypoint(label: np.ndarray, noise_ned: np.ndarray, yaw: float, limit: float) -> np.ndarray:
    """The label (7,) with the world-frame setpoint noise (3,) added to its waypoint, in the yaw frame,
    its norm scaled down to ``limit`` (the task refuses a longer one)."""
    c, s_ = math.cos(yaw), math.sin(yaw)
    n, e, d = noise_ned
    out = np.array(label, np.float64)
    out[:3] += [c * n + s_ * e, -s_ * n + c * e, d]
    norm = float(np.linalg.norm(out[:3]))
    if norm > limit:
        out[:3] *= limit / norm
    return out


def noise_gate(core: _RecordingFlight, waypoint: np.ndarray, yaw: float, reach: float) -> float:
    """The noise's scale: the smallest cylinder clearance at the drone, halfway to the noisy waypoint
    and at it, over ``reach`` (1 at or beyond it; ``reach`` <= 0: always 1)."""
    if reach <= 0:
        return 1.0
    c, s_ = math.cos(yaw), math.sin(yaw)
    f, r, d = waypoint[:3]
    step = np.array([c * f - s_ * r, s_ * f + c * r, d])
    gap = min(float(core.clearance((core.pos[0] + t * step)[None])[0]) for t in (0.0, 0.5, 1.0))
    return min(1.0, max(0.0, gap / reach))


def _meta(s: QuadDatasetSettings, split: str, index: int, seed: int, cam, scene_kind: str) -> dict[str, str]:
    dist_unit = "mm, 0 = nothing hit" if s.distance_encoding == "png16" else "m, inf = nothing hit"
    return {
        "format": F.FORMAT, "version": str(F.VERSION), "dataset": s.name, "split": split,
        "scene_seed": str(seed), "scene_index": str(index), "width": str(cam.width), "height": str(cam.height),
        "K": json.dumps(np.asarray(cam.K).tolist()), "near": repr(float(cam.near)), "far": repr(float(cam.far)),
        "rate_hz": repr(float(s.rate_hz)), "image_encoding": s.image_encoding, "distance_encoding": s.distance_encoding,
        "distance_unit": dist_unit, "min_depth": repr(float(s.min_depth)), "max_depth": repr(float(s.max_depth)),
        F.REQUIRED_KEY: json.dumps(list(REQUIRED)), "scene_kind": scene_kind,
        "label": "expert waypoint: path point expert.lookahead ahead, (forward, right, down) m in the yaw frame, "
                 "+ unit quaternion xyzw of the path heading there relative to the present yaw",
        "config": json.dumps(s.to_dict(), sort_keys=True),
    }


@DATASETS.register("quadrotor", schema=QuadDatasetSettings)
def record_quad_scene(settings: QuadDatasetSettings, split: str, index: int, seed: int, path: str | Path,
                      on_frame: Callable[[], None] | None = None) -> dict[str, Any]:
    """Record scene ``seed`` (the ``index``-th of its split) into ``path``; returns its summary."""
    from uwrl.recording.writer import RunRecorder
    from uwrl.sim import quadrotor as _declares_sim  # noqa: F401  (sim=quadrotor; a spawned worker has only this module)

    s = settings_from(settings)
    cfg = s.sim_config()
    cfg.seed = int(seed)
    sim = SIMS.get("quadrotor")(cfg)
    try:
        core = _RecordingFlight("quad_waypoint", 1, s.task_settings(), sim=sim, seed=int(seed))
        core.reset(scene=sim.scene)
        expert = QuadExpert(s.expert)
        expert.attach_core(core)
        cam = sim.camera
        T, S = s.frames_per_sequence, s.sequences_per_scene
        warm = int(round(s.warmup_s * s.rate_hz))
        period_ns = int(round(1e9 / s.rate_hz))
        decay = math.exp(-1.0 / (s.rate_hz * s.noise_tau))             # OU step over one frame period
        kick = s.noise_std * math.sqrt(1.0 - decay * decay)
        limit = core.s.max_waypoint
        enc = None if s.image_encoding == "raw" else s.image_encoding
        denc = None if s.distance_encoding == "raw32" else "png"
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        frames = sequences = collisions = 0
        meta = _meta(s, split, index, seed, cam, core.scene_config.kind)
        with RunRecorder(path, metadata={F.META: meta}, chunk_size=s.chunk_kb * 1024) as rec:
            for q in range(S):
                rng = np.random.default_rng([s.seed, int(seed), q])
                position, yaw = sample_start(core, rng, s)
                core.place(position, yaw)
                noise = rng.normal(0.0, s.noise_std, 3)                  # from the stationary distribution
                for k in range(-warm, T):
                    label = expert.waypoints()[0]
                    yaw = float(core.yaw[0])
                    clearance = float(core.clearance()[0])
                    gate = noise_gate(core, noisy_waypoint(label, noise, yaw, limit), yaw, s.noise_clearance)
                    command = noisy_waypoint(label, gate * noise, yaw, limit)
                    if k >= 0:
                        t_ns = (1 + q * (T + 1) + k) * period_ns
                        out = sim.render()
                        depth = np.where(out["hit"], out["depth"], np.float32(np.inf)).astype(np.float32)
                        rec.image(F.IMAGE, t_ns, out["rgb"], "camera_left", enc)
                        rec.image(F.DEPTH, t_ns, F.encode_distance(depth, s.distance_encoding), "camera_left", denc)
                        rec.calibration(F.CALIB_LEFT, t_ns, cam.width, cam.height, out["K"], "camera_left")
                        rec.pose(F.VEHICLE_POSE, t_ns, core.pos[0], core.quat[0], frame_id="ned")
                        rec.pose(F.CAMERA_POSE, t_ns, out["camera_position_ned"], out["camera_quat_ned"], frame_id="ned")
                        row = {"split": split, "scene_seed": int(seed), "sequence": q, "frame": k,
                               "time_s": round(float(sim.time), 6), "label": [float(v) for v in label],
                               "command": [float(v) for v in command],
                               "clearance": round(clearance, 6), "noise_gate": round(gate, 6),
                               "velocity": [float(v) for v in core.vel[0]]}
                    _, _, _, _, info = core.step(command[None])
                    noise = decay * noise + kick * rng.normal(0.0, 1.0, 3)
                    hit = bool(info["collision"][0])
                    if k >= 0:
                        rec.frame(t_ns, {**row, "collision": hit})
                        frames += 1
                        if k == 0:
                            sequences += 1
                        if on_frame is not None:
                            on_frame()
                    if hit or info["escape"][0] or info["success"][0]:
                        collisions += hit
                        break
        return {"path": str(path), "split": split, "scene_seed": int(seed), "scene_index": int(index),
                "frames": frames, "sequences": sequences, "collisions": collisions}
    finally:
        sim.close()
