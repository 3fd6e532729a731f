"""Domain randomisation (``randomize=<preset>``, conf/randomize/): per-episode draws of the water,
the light, the camera's effects, the vehicle and the current, from ranges given as data.

A preset names what it randomises; a part left null keeps the sim's configured value. Each range
is ``[low, high]`` (uniform; ``low == high`` fixes the value). The draw of an episode is a plain
dict (what the records carry, see :meth:`DomainSampler.draw`); applying it never touches the
sim's config object, which all envs share:

* water: a preset of ``types`` (uniform; empty = the sim's own water), its beta_D and beta_B times
  ``attenuation_scale``, its B_inf times ``backscatter_scale``; the site's depth below the surface
  ``depth_offset`` (``optics.depth_offset``: how much of the sun is left);
* light: the vehicle light on with ``probability``, at ``intensity`` (``optics.light_intensity``);
* camera: sensor noise, forward-scatter blur and marine snow (``optics.*``);
* vehicle: mass, inertia and displaced volume times ``mass_scale`` (a payload trimmed as the file's
  vehicle is, so W - B scales with the mass); the damping a blend, weight ``damping_blend``,
  between two of the vehicle file's ``parameter_sets`` (``damping_sets``), times ``damping_scale``;
  the thrust curve times ``thrust_scale``. Added mass keeps the file's values (it depends on the
  hull's shape, not its load). The velocity controller keeps the nominal model: it does not know
  the draw, as a real one would not;
* current: a horizontal current of ``speed`` toward ``direction_deg`` (world NED, 0 = north,
  90 = east) added to the configured mean.

Draws come from a generator the task core seeds from its own seed stream (the obstacle task: the
episode's scene seed; the waypoint task: its seed), so a run's seed fixes every episode's draw.
A draw travels beside the observations as one float64 row (:meth:`DomainSampler.encode`, decoded
by :meth:`DomainSampler.decode`), so a trainer's episode records get it from any collector's
batches, worker processes included.
Optics apply only where a camera renders; a state-only task applies vehicle and current and
records the rest as not applicable (``DomainSampler.applied``).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional

import numpy as np

from .optics import OpticsConfig, WaterType, available_waters, load_water
from .vehicles import VehicleParams, load_vehicle

__all__ = ["DomainRandomization", "WaterRanges", "LightRanges", "CameraRanges", "VehicleRanges", "CurrentRanges",
           "DomainSampler", "randomization_of", "vary_params", "PARTS", "DOMAIN_STREAM"]

PARTS = ("water", "light", "camera", "vehicle", "current")
DOMAIN_STREAM = 0xD0             # the draws' generator key beside a core's seed: its own stream, no other draw moves
OPTICAL_PARTS = ("water", "light", "camera")


def _range(value, key: str, lo_ok: float = 0.0, integer: bool = False) -> tuple[float, float]:
    """A checked [low, high] pair (low <= high, both >= lo_ok)."""
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"randomize.{key} must be [low, high] (got {value!r}) (fix: e.g. randomize.{key}=[0.0, 1.0])") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        raise ValueError(f"randomize.{key}: low {lo:g} > high {hi:g} or not finite (fix: randomize.{key}=[{min(lo, hi):g}, "
                         f"{max(lo, hi):g}])")
    if lo < lo_ok:
        raise ValueError(f"randomize.{key}: low {lo:g} is below {lo_ok:g} (fix: a range within [{lo_ok:g}, ...])")
    if integer and (lo != int(lo) or hi != int(hi)):
        raise ValueError(f"randomize.{key} takes whole numbers (got [{lo:g}, {hi:g}]) (fix: e.g. [0, 20])")
    return lo, hi


@dataclass
class WaterRanges:
    types: list[str] = field(default_factory=list)   # conf/water presets drawn uniformly; [] = the sim's water
    attenuation_scale: list[float] = field(default_factory=lambda: [1.0, 1.0])   # x beta_D and beta_B
    backscatter_scale: list[float] = field(default_factory=lambda: [1.0, 1.0])   # x B_inf
    depth_offset: list[float] = field(default_factory=lambda: [0.0, 0.0])        # m below the surface (sun)

    def __post_init__(self) -> None:
        self.types = [str(t) for t in self.types]
        known = available_waters()
        bad = [t for t in self.types if t not in known]
        if bad:
            raise ValueError(f"randomize.water.types: unknown water {', '.join(bad)}; known: {', '.join(known)} "
                             f"(fix: names of conf/water/*.yaml)")
        self.attenuation_scale = list(_range(self.attenuation_scale, "water.attenuation_scale", 1e-6))
        self.backscatter_scale = list(_range(self.backscatter_scale, "water.backscatter_scale"))
        self.depth_offset = list(_range(self.depth_offset, "water.depth_offset"))


@dataclass
class LightRanges:
    probability: float = 0.0                                       # chance per episode that the light is on
    intensity: list[float] = field(default_factory=lambda: [1.0, 1.0])   # optics.light_intensity when on

    def __post_init__(self) -> None:
        if not (isinstance(self.probability, (int, float)) and 0.0 <= self.probability <= 1.0):
            raise ValueError(f"randomize.light.probability must be in [0, 1] (got {self.probability!r}) "
                             f"(fix: e.g. randomize.light.probability=0.5)")
        self.intensity = list(_range(self.intensity, "light.intensity"))


@dataclass
class CameraRanges:
    noise_std: list[float] = field(default_factory=lambda: [0.0, 0.0])        # optics.noise_std, image units
    forward_scatter: list[float] = field(default_factory=lambda: [0.0, 0.0])  # optics.forward_scatter, 1/m
    blur_sigma_px: list[float] = field(default_factory=lambda: [1.5, 1.5])    # optics.blur_sigma_px
    marine_snow: list[int] = field(default_factory=lambda: [0, 0])            # optics.marine_snow, specks

    def __post_init__(self) -> None:
        self.noise_std = list(_range(self.noise_std, "camera.noise_std"))
        self.forward_scatter = list(_range(self.forward_scatter, "camera.forward_scatter"))
        self.blur_sigma_px = list(_range(self.blur_sigma_px, "camera.blur_sigma_px"))
        self.marine_snow = [int(v) for v in _range(self.marine_snow, "camera.marine_snow", integer=True)]


@dataclass
class VehicleRanges:
    mass_scale: list[float] = field(default_factory=lambda: [1.0, 1.0])       # x mass, inertia, volume
    damping_sets: list[str] = field(default_factory=list)    # two parameter_sets of the vehicle file; [] = its damping
    damping_blend: list[float] = field(default_factory=lambda: [0.0, 1.0])    # weight of the second set
    damping_scale: list[float] = field(default_factory=lambda: [1.0, 1.0])    # x the (blended) damping
    thrust_scale: list[float] = field(default_factory=lambda: [1.0, 1.0])     # x the thrust curve

    def __post_init__(self) -> None:
        self.damping_sets = [str(s) for s in self.damping_sets]
        if len(self.damping_sets) not in (0, 2):
            raise ValueError(f"randomize.vehicle.damping_sets names two parameter sets or none (got {self.damping_sets}) "
                             f"(fix: e.g. [vonbenzon2022, wu2018], or [])")
        self.mass_scale = list(_range(self.mass_scale, "vehicle.mass_scale", 1e-3))
        self.damping_blend = list(_range(self.damping_blend, "vehicle.damping_blend"))
        if self.damping_blend[1] > 1.0:
            raise ValueError(f"randomize.vehicle.damping_blend must lie in [0, 1] (got {self.damping_blend}) "
                             f"(fix: e.g. [0.0, 1.0]: from the first set to the second)")
        self.damping_scale = list(_range(self.damping_scale, "vehicle.damping_scale"))
        self.thrust_scale = list(_range(self.thrust_scale, "vehicle.thrust_scale", 1e-3))


@dataclass
class CurrentRanges:
    speed: list[float] = field(default_factory=lambda: [0.0, 0.0])            # m/s, horizontal
    direction_deg: list[float] = field(default_factory=lambda: [0.0, 360.0])  # toward, NED: 0 north, 90 east

    def __post_init__(self) -> None:
        self.speed = list(_range(self.speed, "current.speed"))
        self.direction_deg = list(_range(self.direction_deg, "current.direction_deg", -360.0))


@dataclass
class DomainRandomization:
    """The ranges of ``randomize=<preset>``; a part left null is not randomised (``none``: nothing is)."""

    water: Optional[WaterRanges] = None
    light: Optional[LightRanges] = None
    camera: Optional[CameraRanges] = None
    vehicle: Optional[VehicleRanges] = None
    current: Optional[CurrentRanges] = None

    def __post_init__(self) -> None:
        for name, cls in zip(PARTS, (WaterRanges, LightRanges, CameraRanges, VehicleRanges, CurrentRanges)):
            v = getattr(self, name)
            if v is not None and not isinstance(v, cls):
                if not isinstance(v, Mapping):
                    raise ValueError(f"randomize.{name} must be a mapping of ranges or null (got {v!r}) "
                                     f"(fix: see conf/randomize/underwater.yaml)")
                known = {f.name for f in dataclasses.fields(cls)}
                extra = sorted(set(v) - known)
                if extra:
                    raise ValueError(f"randomize.{name}: unknown key(s) {', '.join(extra)} (fix: use {', '.join(sorted(known))})")
                setattr(self, name, cls(**dict(v)))

    @property
    def active(self) -> bool:
        return any(getattr(self, p) is not None for p in PARTS)

    def parts(self) -> list[str]:
        return [p for p in PARTS if getattr(self, p) is not None]

    @classmethod
    def from_mapping(cls, m: Any) -> "DomainRandomization":
        """From a dict, an OmegaConf node (a run's config.yaml, typed or not), an instance or None (off)."""
        if m is None or isinstance(m, cls):
            return m or cls()
        try:
            from omegaconf import DictConfig, OmegaConf

            if isinstance(m, DictConfig):
                m = OmegaConf.to_container(m, resolve=True)
        except ImportError:  # pragma: no cover
            pass
        if dataclasses.is_dataclass(m):
            m = {f.name: getattr(m, f.name) for f in dataclasses.fields(m)}
        m = {k: (dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v) for k, v in dict(m).items()}
        extra = sorted(set(m) - set(PARTS))
        if extra:
            raise ValueError(f"randomize: unknown key(s) {', '.join(extra)} (fix: use {', '.join(PARTS)})")
        return cls(**m)


def randomization_of(cfg) -> DomainRandomization:
    """The experiment's ``randomize`` node as :class:`DomainRandomization` (absent: off)."""
    node = cfg.get("randomize") if hasattr(cfg, "get") else getattr(cfg, "randomize", None)
    return DomainRandomization.from_mapping(node)


def vary_params(p: VehicleParams, mass_scale: float = 1.0, damping_linear=None, damping_quadratic=None,
                thrust_scale: float = 1.0) -> VehicleParams:
    """``p`` with mass, inertia and volume times ``mass_scale``, the given damping magnitudes and the thrust
    curve times ``thrust_scale`` (the same change :meth:`FossenModel.vary` makes to one row)."""
    changes: dict[str, Any] = {}
    if mass_scale != 1.0:
        changes.update(mass=p.mass * mass_scale, volume=p.volume * mass_scale, inertia=p.inertia * mass_scale)
    if damping_linear is not None:
        changes["damping_linear"] = np.asarray(damping_linear, np.float64)
    if damping_quadratic is not None:
        changes["damping_quadratic"] = np.asarray(damping_quadratic, np.float64)
    if thrust_scale != 1.0:
        changes.update(thrust_forward_max=p.thrust_forward_max * thrust_scale,
                       thrust_reverse_max=p.thrust_reverse_max * thrust_scale)
        if p.thrust_table is not None:
            changes["thrust_table"] = p.thrust_table * np.array([[1.0], [thrust_scale]])
    return p.replace(**changes) if changes else p


class DomainSampler:
    """Draws of one :class:`DomainRandomization` around a task's nominal sim: ``vehicle`` (the file's
    parameters), ``water`` / ``optics`` (the sim's; None for a task without a camera) and the
    configured current mean. ``applied``: the parts this task applies."""

    def __init__(self, cfg: DomainRandomization, vehicle: VehicleParams, water: WaterType | None = None,
                 optics: OpticsConfig | None = None):
        self.cfg, self.vehicle, self.water, self.optics = cfg, vehicle, water, optics
        camera = optics is not None
        self.applied = [p for p in cfg.parts() if camera or p not in OPTICAL_PARTS]
        self.not_applied = [p for p in cfg.parts() if p not in self.applied]
        self._sets = None
        self._waters: dict[str, WaterType] = {}
        v = cfg.vehicle
        if v is not None and v.damping_sets:
            self._sets = [self._damping_set(name) for name in v.damping_sets]
        w = cfg.water
        self._water_names = (list(w.types) or [water.name]) if "water" in self.applied else []
        # the row layout of encode: each key of a draw (fixed by the parts applied) and its width
        self._layout = [(k, len(x) if isinstance(x, list) else 1) for k, x in self.draw(np.random.default_rng(0)).items()]
        self.width = sum(n for _, n in self._layout)

    def _damping_set(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        src = self.vehicle.source
        try:
            p = load_vehicle(src, {"parameter_set": name})
        except ValueError:
            raise ValueError(f"randomize.vehicle.damping_sets: vehicle '{self.vehicle.name}' has no parameter set "
                             f"'{name}' (fix: two of its file's parameter_sets, or randomize.vehicle.damping_sets=[] "
                             f"with a damping_scale range, e.g. randomize=dynamics)") from None
        return p.damping_linear, p.damping_quadratic

    # ------------------------------------------------------------------ draws
    def draw(self, rng: np.random.Generator) -> dict:
        """One episode's values (JSON-able), drawn in a fixed order from ``rng``."""
        c, out = self.cfg, {}
        if "water" in self.applied:
            w = c.water
            out["water"] = str(w.types[int(rng.integers(len(w.types)))]) if w.types else self.water.name
            out["attenuation_scale"] = float(rng.uniform(*w.attenuation_scale))
            out["backscatter_scale"] = float(rng.uniform(*w.backscatter_scale))
            out["depth_offset_m"] = float(rng.uniform(*w.depth_offset))
        if "light" in self.applied:
            on = bool(rng.random() < c.light.probability)
            level = float(rng.uniform(*c.light.intensity))
            out["light_intensity"] = level if on else 0.0
        if "camera" in self.applied:
            k = c.camera
            out["noise_std"] = float(rng.uniform(*k.noise_std))
            out["forward_scatter"] = float(rng.uniform(*k.forward_scatter))
            out["blur_sigma_px"] = float(rng.uniform(*k.blur_sigma_px))
            out["marine_snow"] = int(rng.integers(k.marine_snow[0], k.marine_snow[1] + 1))
        if "vehicle" in self.applied:
            v = c.vehicle
            s = float(rng.uniform(*v.mass_scale))
            out["mass_scale"] = s
            out["mass_kg"] = self.vehicle.mass * s
            if self._sets is not None:
                out["damping_blend"] = float(rng.uniform(*v.damping_blend))
            out["damping_scale"] = float(rng.uniform(*v.damping_scale))
            out["thrust_scale"] = float(rng.uniform(*v.thrust_scale))
        if "current" in self.applied:
            speed = float(rng.uniform(*c.current.speed))
            heading = float(rng.uniform(*c.current.direction_deg))
            out["current_speed"] = speed
            out["current_direction_deg"] = heading
            out["current_ned"] = [speed * math.cos(math.radians(heading)), speed * math.sin(math.radians(heading)), 0.0]
        return out

    # ------------------------------------------------------------ a draw as a row
    def encode(self, draws) -> np.ndarray:
        """(n, width) float64 rows of ``draws`` (a list of draws or None: a NaN row), exact: a draw's
        floats are float64 already, its water a preset's index, its speck count a whole number."""
        out = np.full((len(draws), self.width), np.nan)
        for i, d in enumerate(draws):
            if d is None:
                continue
            j = 0
            for k, n in self._layout:
                x = d[k]
                out[i, j:j + n] = self._water_names.index(x) if k == "water" else x
                j += n
        return out

    def decode(self, row) -> dict | None:
        """The draw of one :meth:`encode` row (None for a NaN row: no draw yet)."""
        row = np.asarray(row, np.float64)
        if row.shape != (self.width,):
            raise ValueError(f"a domain row has {row.size} values, this sampler's draws {self.width} "
                             f"(fix: decode with the sampler of the run's own randomize settings)")
        if np.isnan(row).all():
            return None
        out, j = {}, 0
        for k, n in self._layout:
            x = row[j:j + n]
            j += n
            if k == "water":
                out[k] = self._water_names[int(x[0])]
            elif k == "marine_snow":
                out[k] = int(x[0])
            else:
                out[k] = [float(v) for v in x] if k == "current_ned" else float(x[0])
        return out

    # ------------------------------------------------------------ what a draw is
    def damping_of(self, draw: dict) -> tuple[np.ndarray, np.ndarray]:
        """(linear, quadratic) damping magnitudes (6,) of a draw."""
        if self._sets is None:
            lin, quad = self.vehicle.damping_linear, self.vehicle.damping_quadratic
        else:
            w = draw["damping_blend"]
            (l0, q0), (l1, q1) = self._sets
            lin, quad = (1.0 - w) * l0 + w * l1, (1.0 - w) * q0 + w * q1
        k = draw.get("damping_scale", 1.0)
        return lin * k, quad * k

    def vehicle_of(self, draw: dict) -> VehicleParams:
        if "mass_scale" not in draw:
            return self.vehicle
        lin, quad = self.damping_of(draw)
        return vary_params(self.vehicle, draw["mass_scale"], lin, quad, draw["thrust_scale"])

    def water_of(self, draw: dict) -> WaterType:
        if "water" not in draw:
            return self.water
        if not self.cfg.water.types:
            w = self.water
        else:
            w = self._waters.get(draw["water"]) or self._waters.setdefault(draw["water"], load_water(draw["water"]))
        a, s = draw["attenuation_scale"], draw["backscatter_scale"]
        if a == 1.0 and s == 1.0:
            return w
        bD, bB = w.beta_D * a, w.beta_B * a
        bD.setflags(write=False)
        bB.setflags(write=False)
        return dataclasses.replace(w, beta_D=bD, beta_B=bB, backscatter_scale=w.backscatter_scale * s)

    def optics_of(self, draw: dict) -> OpticsConfig:
        changes = {}
        if "depth_offset_m" in draw:
            changes["depth_offset"] = draw["depth_offset_m"]
        if "light_intensity" in draw:
            changes["light_intensity"] = draw["light_intensity"]
        for k in ("noise_std", "forward_scatter", "blur_sigma_px", "marine_snow"):
            if k in draw:
                changes[k] = draw[k]
        return dataclasses.replace(self.optics, **changes) if changes else self.optics

    def current_of(self, draw: dict) -> np.ndarray:
        """The current mean (3,) NED m/s the draw adds to the configured one."""
        return np.asarray(draw.get("current_ned", (0.0, 0.0, 0.0)), np.float64)

    def describe(self) -> dict:
        """The ranges (what a figure's settings print) and which parts this task applies."""
        out = {p: dataclasses.asdict(getattr(self.cfg, p)) for p in self.cfg.parts()}
        out["applied"] = list(self.applied)
        if self.not_applied:
            out["not_applied"] = f"{', '.join(self.not_applied)}: this task renders no camera"
        return out

