"""The underwater backend's part of the dataset recorder (uwrl.data.record is the rest: splits,
scenes, manifest, index): a stereo rig on the BlueROV2, the wander policy under the velocity
controller, and per frame the left/right underwater RGB in each water type, the clean render,
depth, range, transmission, poses and the ``/uwrl/frame`` record."""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, ClassVar, Mapping

import numpy as np

from uwrl.registry import DATASETS, SIMS

from . import format as F
from .format import DatasetError
from .policy import WanderPolicyConfig
from .settings import DatasetSettings, finite, need, plain, settings_from


# ----------------------------------------------------------------------------- settings
@dataclass
class UnderwaterDatasetSettings(DatasetSettings):
    """An underwater dataset preset (``simulator: underwater``): the stereo rig's ``baseline``, the
    ``water_types`` cycled over the sequences, and the wander ``policy``."""

    simulator: str = "underwater"
    water_types: list[str] = field(default_factory=lambda: ["coastal_1C"])   # conf/water/ presets, cycled
                                                        # over the sequences of each split
    baseline: float = 0.12                # m, stereo: the right camera sits this far along body +y (starboard)
    policy: WanderPolicyConfig = field(default_factory=WanderPolicyConfig)

    policy_summary: ClassVar[str] = ("wander: cruise with OU-smoothed yaw/heave-rate walks, ground-truth-depth obstacle "
                                     "avoidance (uwrl.data.policy.WanderPolicy)")

    def __post_init__(self) -> None:
        if isinstance(self.policy, Mapping):
            extra = sorted(set(self.policy) - {f.name for f in fields(WanderPolicyConfig)})
            need(not extra, f"unknown key(s) {', '.join('policy.' + k for k in extra)} "
                            f"(fix: use {', '.join(f.name for f in fields(WanderPolicyConfig))})")
            self.policy = WanderPolicyConfig(**dict(self.policy))
        self.water_types = [str(w) for w in self.water_types]
        super().__post_init__()

    def check_backend(self) -> None:
        need(finite(self.baseline) and self.baseline > 0, f"baseline must be > 0 m (got {self.baseline!r}) (fix: e.g. baseline=0.12)")
        need(isinstance(self.water_types, list) and len(self.water_types) >= 1,
             "water_types must list at least one conf/water preset (fix: e.g. water_types=[coastal_1C])")
        need(len(set(self.water_types)) == len(self.water_types), f"water_types has duplicates ({self.water_types}) "
                                                                  f"(fix: name each preset once)")
        from uwrl.sim.optics import available_waters, load_water

        for w in self.water_types:
            need(w.endswith((".yaml", ".yml")) or w in available_waters(),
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

    def check_rig(self) -> None:
        sc = self.sim_config().scene
        need(2 * self.policy.depth_margin < sc.z_max - sc.z_min,
             f"policy.depth_margin={self.policy.depth_margin} m leaves no depth inside the scene's band "
             f"[{sc.z_min}, {sc.z_max}] m (fix: policy.depth_margin < {(sc.z_max - sc.z_min) / 2:g})")

    def sim_config(self):
        """The backend's resolved settings (``UnderwaterConfig``) with this dataset's overrides."""
        from uwrl.sim.underwater import UnderwaterConfig

        try:
            return UnderwaterConfig.from_mapping({k: v for k, v in self.sim.items() if k != "seed"})
        except (ValueError, TypeError) as e:
            raise ValueError(f"dataset: sim: {str(e).splitlines()[0]}") from None

    def rig(self) -> dict[str, Any]:
        return {"baseline": self.baseline,
                "right_camera": "left camera + baseline along body +y (starboard), same orientation and K"}

    def content_config(self) -> dict[str, Any]:
        """The neutral content plus the water presets' coefficients (so a changed preset shows)."""
        from uwrl.sim.optics import load_water

        d = super().content_config()
        d["waters"] = {w: {"beta": [float(x) for x in load_water(w).beta],
                           "veiling_light": [float(x) for x in load_water(w).veiling_light],
                           **{k: [float(x) for x in getattr(load_water(w), k)] for k in ("beta_B", "K_d", "b")}}
                       for w in self.water_types}
        return plain(d)


# ----------------------------------------------------------------------------- stereo rig
class StereoRig:
    """The sim's camera (left) and a copy of it ``baseline`` metres along body +y (right), same
    orientation and intrinsics; ``capture`` renders both and applies a water type."""

    def __init__(self, sim, baseline: float):
        from uwrl.sim.camera import Camera

        self.sim = sim
        self.left = sim.camera
        x, y, z = self.left.cfg.mount_position
        self.right = Camera(dataclasses.replace(self.left.cfg, mount_position=(x, y + float(baseline), z)))
        self.baseline = float(baseline)
        self.optics = sim.cfg.optics

    def capture(self, water, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """clean, image, right (H, W, 3) uint8; depth, range (H, W) float32 m with +inf where nothing
        is hit; transmission (H, W) float32 of the reference channel; K; camera pose (NED)."""
        from uwrl.sim.optics import to_uint8, underwater

        sim = self.sim
        p, q = sim.position, sim.quat
        L = self.left.render(sim.client, p, q)
        R = self.right.render(sim.client, p, q)
        uw_l = underwater(L["rgb"], L["range"], water, self.optics, rng, hit=L["hit"],
                          camera_depth=self.left.center_depth(p, q), ray_down=self.left.ray_down(q),
                          unit_rays=self.left.unit_rays)
        uw_r = underwater(R["rgb"], R["range"], water, self.optics, rng, hit=R["hit"],
                          camera_depth=self.right.center_depth(p, q), ray_down=self.right.ray_down(q),
                          unit_rays=self.right.unit_rays)
        depth = np.where(L["hit"], L["depth"], np.float32(np.inf)).astype(np.float32)
        rng_m = np.where(L["hit"], L["range"], np.float32(np.inf)).astype(np.float32)
        return {"clean": L["rgb"], "image": to_uint8(uw_l["image"]), "right": to_uint8(uw_r["image"]),
                "depth": depth, "range": rng_m, "transmission": uw_l["transmission"].astype(np.float32),
                "hit": L["hit"], "right_hit": R["hit"], "K": L["K"],
                "camera_position_ned": L["camera_position_ned"], "camera_quat_ned": L["camera_quat_ned"],
                "position_ned": np.asarray(p, np.float64), "quat_ned": np.asarray(q, np.float64)}


# ------------------------------------------------------------------------------ one scene
def _seg_point_dist(p, a, b) -> float:
    ab = b - a
    t = 0.0 if not ab.any() else float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def sample_start(sim, rng: np.random.Generator, settings: UnderwaterDatasetSettings, depth_limits) -> list[float]:
    """A seeded start pose eta (NED + ZYX Euler): clear of every obstacle footprint by
    ``policy.start_clearance``, inside the field by ``policy.boundary_margin``, at a random depth
    of the band, heading so that ``policy.turn_distance`` is free ahead."""
    from uwrl.sim.frames import euler_to_quat
    from uwrl.sim.scenes import footprint

    from .policy import free_distances

    c, sc = settings.policy, sim.scene.config
    caps = [footprint(o) for o in sim.scene if o.kind != "seafloor"]
    hn = max(0.5, sc.length / 2 - c.boundary_margin)
    he = max(0.5, sc.width / 2 - c.boundary_margin)
    for _ in range(200):
        pt = np.array([rng.uniform(-hn, hn), rng.uniform(-he, he)])
        if any(_seg_point_dist(pt, a, b) - r < c.start_clearance for a, b, r in caps):
            continue
        z = float(rng.uniform(*depth_limits))
        for _ in range(8):
            psi = float(rng.uniform(-math.pi, math.pi))
            out = sim.camera.render(sim.client, [pt[0], pt[1], z], euler_to_quat(np.array([0.0, 0.0, psi])))
            depth = np.where(out["hit"], out["depth"], np.inf)
            if free_distances(depth, sim.camera.far)[1] >= c.turn_distance:
                return [float(pt[0]), float(pt[1]), z, 0.0, 0.0, psi]
    raise DatasetError(f"dataset: no collision-free start pose with {c.turn_distance:g} m free ahead in scene "
                       f"{sim.scene.seed} after 200 tries (fix: lower policy.start_clearance / policy.turn_distance "
                       f"or fewer obstacles in sim.scene)")


def _meta(settings: UnderwaterDatasetSettings, split: str, index: int, seed: int, cam, optics, waters) -> dict[str, str]:
    dist_unit = "mm, 0 = nothing hit" if settings.distance_encoding == "png16" else "m, inf = nothing hit"
    return {
        "format": F.FORMAT, "version": str(F.VERSION), "dataset": settings.name, "split": split,
        "scene_seed": str(seed), "scene_index": str(index), "width": str(cam.width), "height": str(cam.height),
        "K": json.dumps(np.asarray(cam.K).tolist()), "baseline": repr(float(settings.baseline)),
        "near": repr(float(cam.near)), "far": repr(float(cam.far)), "rate_hz": repr(float(settings.rate_hz)),
        "image_encoding": settings.image_encoding, "distance_encoding": settings.distance_encoding,
        "distance_unit": dist_unit, "transmission_scale": "65535" if settings.distance_encoding == "png16" else "1",
        "reference_channel": optics.reference_channel,
        "waters": json.dumps({w.name: {"beta": [float(x) for x in w.beta], "veiling_light": [float(x) for x in w.veiling_light],
                                       "source": w.source} for w in waters}),
        "min_depth": repr(float(settings.min_depth)), "max_depth": repr(float(settings.max_depth)),
        "config": json.dumps(settings.to_dict(), sort_keys=True),
    }


@DATASETS.register("underwater", schema=UnderwaterDatasetSettings)
def record_scene(settings: UnderwaterDatasetSettings, split: str, index: int, seed: int, path: str | Path,
                 on_frame: Callable[[], None] | None = None) -> dict[str, Any]:
    """Record scene ``seed`` (the ``index``-th of its split) into ``path``; returns its summary."""
    from uwrl.control.velocity import VelocityController
    from uwrl.recording.writer import RunRecorder
    from uwrl.sim.optics import load_water
    from uwrl.sim import underwater as _declares_sim  # noqa: F401  (sim=underwater; a spawned worker has only this module)

    from .policy import WanderPolicy

    settings = settings_from(settings)
    cfg = settings.sim_config()
    cfg.seed = int(seed)
    sim = SIMS.get("underwater")(cfg)
    try:
        waters = [load_water(w) for w in settings.water_types]
        rig = StereoRig(sim, settings.baseline)
        cam, sc, pc = sim.camera, sim.scene.config, settings.policy
        limits = (sc.z_min + pc.depth_margin, sc.z_max - pc.depth_margin)
        ctrl = VelocityController(sim.params, 1, dt=sim.control_dt, depth_limits=limits)
        policy = WanderPolicy(pc, 1.0 / settings.rate_hz, cam.far, (sc.length, sc.width))
        steps, T = settings.steps_per_frame, settings.frames_per_sequence
        warm = int(round(settings.warmup_s * settings.rate_hz))
        period_ns = int(round(1e9 / settings.rate_hz))
        enc = None if settings.image_encoding == "raw" else settings.image_encoding
        denc = None if settings.distance_encoding == "raw32" else "png"
        S = settings.sequences_per_scene
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        frames = sequences = collisions = 0
        water_frames: dict[str, int] = {}
        meta = _meta(settings, split, index, seed, cam, sim.cfg.optics, waters)
        with RunRecorder(path, metadata={F.META: meta}, chunk_size=settings.chunk_kb * 1024) as rec:
            for s in range(S):
                rng = np.random.default_rng([settings.seed, int(seed), s])
                optics_rng = np.random.default_rng([settings.seed, int(seed), s, 1])
                water = waters[(index * S + s) % len(waters)]
                eta0 = sample_start(sim, rng, settings, limits)
                sim.reset(eta=eta0)
                ctrl.reset(depth=eta0[2])
                policy.reset(rng)

                def act(depth):
                    eta, nu = sim.eta, sim.nu
                    cmd = policy(depth, eta)
                    thr = []
                    hit = False
                    for _ in range(steps):
                        e, n = sim.eta, sim.nu
                        u = ctrl(e[None], n[None], cmd[0], cmd[1], heave_rate=cmd[2])[0]
                        sim.step(u)
                        thr.append([round(float(v), 6) for v in u])
                        if sim.collisions():
                            hit = True
                            break
                    return eta, nu, cmd, thr, hit

                collided = False
                for _ in range(warm):                                   # underway before the first frame
                    out = cam.render(sim.client, sim.position, sim.quat)
                    collided = act(np.where(out["hit"], out["depth"], np.inf))[4]
                    if collided:
                        break
                if collided:          # (the start is clear and the policy turns away: should not happen)
                    collisions += 1
                    continue
                sequences += 1
                for k in range(T):
                    t_ns = (1 + s * (T + 1) + k) * period_ns
                    cap = rig.capture(water, optics_rng)
                    rec.image(F.IMAGE_CLEAN, t_ns, cap["clean"], "camera_left", enc)
                    rec.image(F.IMAGE, t_ns, cap["image"], "camera_left", enc)
                    rec.image(F.IMAGE_RIGHT, t_ns, cap["right"], "camera_right", enc)
                    rec.image(F.DEPTH, t_ns, F.encode_distance(cap["depth"], settings.distance_encoding), "camera_left", denc)
                    rec.image(F.RANGE, t_ns, F.encode_distance(cap["range"], settings.distance_encoding), "camera_left", denc)
                    rec.image(F.TRANSMISSION, t_ns, F.encode_transmission(cap["transmission"], settings.distance_encoding),
                              "camera_left", denc)
                    rec.calibration(F.CALIB_LEFT, t_ns, cam.width, cam.height, cap["K"], "camera_left")
                    rec.calibration(F.CALIB_RIGHT, t_ns, cam.width, cam.height, cap["K"], "camera_right",
                                    baseline=settings.baseline)
                    rec.pose(F.VEHICLE_POSE, t_ns, cap["position_ned"], cap["quat_ned"], frame_id="ned")
                    rec.pose(F.CAMERA_POSE, t_ns, cap["camera_position_ned"], cap["camera_quat_ned"], frame_id="ned")
                    t_s = sim.time
                    eta, nu, cmd, thr, collided = act(cap["depth"])
                    rec.frame(t_ns, {
                        "split": split, "scene_seed": int(seed), "sequence": s, "frame": k, "water": water.name,
                        "time_s": round(float(t_s), 6), "command": [float(v) for v in cmd], "mode": policy.mode,
                        "thrusters": thr, "eta": [float(v) for v in eta], "nu": [float(v) for v in nu],
                        "collision": bool(collided)})
                    frames += 1
                    water_frames[water.name] = water_frames.get(water.name, 0) + 1
                    if on_frame is not None:
                        on_frame()
                    if collided:
                        collisions += 1
                        break
        return {"path": str(path), "split": split, "scene_seed": int(seed), "scene_index": int(index),
                "frames": frames, "sequences": sequences, "collisions": collisions, "water_frames": water_frames}
    finally:
        sim.close()
