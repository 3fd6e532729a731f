"""Underwater image formation on top of a clean render (DESIGN.md §3.1), pure NumPy.

Per colour channel c (R, G, B), per pixel, with J the clean image in [0, 1]::

    I_c = J_c * t_c + A_c * (1 - t_c),      t_c = exp(-beta_c * range)

``range`` is the Euclidean distance along the pixel's ray (m), not the planar depth. beta (1/m)
and the veiling light A come from a water preset, ``conf/water/<name>.yaml`` (the Hydra group
``water``; each file names its published source). Pixels that hit nothing have range = inf
(``t = 0``, ``I = A``). The ground-truth ``transmission`` is t of one reference channel
(default green); all three are returned as ``transmission_rgb``.

Optional effects, all off by default and applied in this order:
    * forward scatter: the direct signal ``J t`` is mixed with a Gaussian-blurred copy, weight
      ``1 - exp(-forward_scatter * range)`` on the blurred part (more blur farther away);
    * marine snow: ``marine_snow`` bright specks per frame (seeded), each a small Gaussian
      blob of radius in ``snow_radius_px``;
    * sensor noise: additive Gaussian, std ``noise_std`` (image units in [0, 1]).
The render's uint8 RGB is used as J directly (no gamma handling).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from .mapping import dataclass_from_mapping

__all__ = ["WaterType", "OpticsConfig", "WATER_DIR", "available_waters", "load_water",
           "transmission", "underwater", "UnderwaterImager", "gaussian_blur", "add_marine_snow", "to_uint8", "CHANNELS"]

WATER_DIR = Path(__file__).resolve().parents[2] / "conf" / "water"
CHANNELS = {"r": 0, "g": 1, "b": 2}


@dataclass(frozen=True, eq=False)
class WaterType:
    name: str
    beta: np.ndarray            # (3,) 1/m, R G B
    veiling_light: np.ndarray   # (3,) in [0, 1], R G B
    wavelengths_nm: tuple = (600, 525, 475)
    source: str = ""


@dataclass
class OpticsConfig:
    reference_channel: str = "g"     # channel whose t is the `transmission` output: r | g | b
    forward_scatter: float = 0.0     # 1/m; 0 = off
    blur_sigma_px: float = 1.5       # px, Gaussian of the forward-scattered part
    noise_std: float = 0.0           # additive Gaussian sensor noise, image units [0, 1]; 0 = off
    marine_snow: int = 0             # specks per frame; 0 = off
    snow_radius_px: tuple[float, float] = (0.5, 1.5)
    snow_brightness: tuple[float, float] = (0.3, 0.9)

    def __post_init__(self) -> None:
        self.snow_radius_px = tuple(float(v) for v in self.snow_radius_px)
        self.snow_brightness = tuple(float(v) for v in self.snow_brightness)
        if self.reference_channel not in CHANNELS:
            raise ValueError(f"optics: reference_channel must be r, g or b (got {self.reference_channel!r})")
        if self.forward_scatter < 0 or self.blur_sigma_px < 0 or self.noise_std < 0 or self.marine_snow < 0:
            raise ValueError("optics: forward_scatter, blur_sigma_px, noise_std and marine_snow must be >= 0")
        if not 0 < self.snow_radius_px[0] <= self.snow_radius_px[1]:
            raise ValueError(f"optics: snow_radius_px must be (low, high) with 0 < low <= high (got {self.snow_radius_px})")

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any] | "OpticsConfig" | None) -> "OpticsConfig":
        """Build from a dict/DictConfig; an unknown key is a one-line error."""
        return dataclass_from_mapping(cls, m, "optics")


# ---------------------------------------------------------------------------- presets
def available_waters() -> list[str]:
    return sorted(p.stem for p in WATER_DIR.glob("*.yaml"))


def _water_from_mapping(d: Mapping[str, Any], where: str) -> WaterType:
    for k in ("name", "beta", "veiling_light"):
        if k not in d:
            raise ValueError(f"{where}: missing '{k}' (fix: give name, beta [R, G, B] 1/m, veiling_light [R, G, B])")
    beta = np.asarray(d["beta"], np.float64)
    A = np.asarray(d["veiling_light"], np.float64)
    if beta.shape != (3,) or np.any(beta < 0) or not np.all(np.isfinite(beta)):
        raise ValueError(f"{where}: beta must be 3 finite numbers >= 0 (1/m, R G B), got {d['beta']}")
    if A.shape != (3,) or np.any(A < 0) or np.any(A > 1):
        raise ValueError(f"{where}: veiling_light must be 3 numbers in [0, 1] (R G B), got {d['veiling_light']}")
    beta.setflags(write=False)
    A.setflags(write=False)
    return WaterType(str(d["name"]), beta, A, tuple(d.get("wavelengths_nm", (600, 525, 475))), str(d.get("source", "")))


def load_water(name: str | Path | Mapping[str, Any] | WaterType) -> WaterType:
    """A preset by name (``conf/water/<name>.yaml``), a YAML path, or a mapping with beta/veiling_light."""
    if isinstance(name, WaterType):
        return name
    if isinstance(name, Mapping):
        return _water_from_mapping(name, "water")
    p = Path(str(name))
    if p.suffix not in (".yaml", ".yml"):
        p = WATER_DIR / f"{name}.yaml"
        if not p.exists():
            raise ValueError(f"unknown water '{name}'; known: {', '.join(available_waters())} (fix: water=<one of them>)")
    elif not p.exists():
        raise ValueError(f"water file {p} not found (fix: check the path)")
    try:
        d = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise ValueError(f"{p}: not valid YAML ({str(e).splitlines()[0]}) (fix: correct the syntax)") from None
    if not isinstance(d, Mapping):
        raise ValueError(f"{p}: expected a mapping (fix: see {WATER_DIR / 'jerlov_I.yaml'})")
    return _water_from_mapping(d, str(p))


# ----------------------------------------------------------------------- image model
def transmission(range_m: np.ndarray, beta) -> np.ndarray:
    """t = exp(-beta * range), (H, W) -> (H, W, 3) float32; range = inf gives 0."""
    r = np.asarray(range_m, np.float32)
    nb = -np.asarray(beta, np.float32)
    t = np.empty(r.shape + (3,), np.float32)
    for c in range(3):   # channel by channel: broadcasting over a last axis of 3 is ~4x slower
        np.multiply(nb[c], r, out=t[..., c])
    return np.exp(t, out=t)


def gaussian_blur(img: np.ndarray, sigma: float) -> np.ndarray:
    """Separable Gaussian blur of (H, W[, C]) float32 with edge replication (radius 3 sigma)."""
    if sigma <= 0:
        return img
    rad = max(1, int(np.ceil(3.0 * sigma)))
    x = np.arange(-rad, rad + 1, dtype=np.float32)
    k = np.exp(-0.5 * (x / sigma) ** 2)
    k /= k.sum()
    out = np.asarray(img, np.float32)
    for axis in (0, 1):
        pad = [(0, 0)] * out.ndim
        pad[axis] = (rad, rad)
        padded = np.pad(out, pad, mode="edge")
        n = out.shape[axis]
        sl = [slice(None)] * out.ndim
        acc = np.zeros_like(out)
        for i, w in enumerate(k):
            sl[axis] = slice(i, i + n)
            acc += w * padded[tuple(sl)]
        out = acc
    return out


def add_marine_snow(img: np.ndarray, n: int, rng: np.random.Generator, radius_px=(0.5, 1.5),
                    brightness=(0.3, 0.9)) -> np.ndarray:
    """Blend n bright Gaussian specks (seeded by rng) over an (H, W, 3) float image in [0, 1]."""
    if n <= 0:
        return img
    H, W = img.shape[:2]
    cy, cx = rng.uniform(0, H, n), rng.uniform(0, W, n)
    r = rng.uniform(*radius_px, n)
    a = rng.uniform(*brightness, n)
    yy, xx = np.arange(H, dtype=np.float32)[:, None], np.arange(W, dtype=np.float32)[None, :]
    alpha = np.zeros((H, W), np.float32)
    for i in range(n):   # each speck touches a small window only
        rad = int(np.ceil(3 * r[i]))
        y0, y1 = max(0, int(cy[i]) - rad), min(H, int(cy[i]) + rad + 1)
        x0, x1 = max(0, int(cx[i]) - rad), min(W, int(cx[i]) + rad + 1)
        if y0 >= y1 or x0 >= x1:
            continue
        g = a[i] * np.exp(-((yy[y0:y1] - cy[i]) ** 2 + (xx[:, x0:x1] - cx[i]) ** 2) / (2 * r[i] ** 2))
        alpha[y0:y1, x0:x1] = np.maximum(alpha[y0:y1, x0:x1], g)
    return img + alpha[..., None] * (1.0 - img)


class UnderwaterImager:
    """:func:`underwater` then :func:`to_uint8` for one image size, channel-first and into reused
    arrays: what a camera env needs each frame. Same numbers as ``to_uint8(underwater(...)["image"])``
    (tested); with blur, noise or snow on it calls :func:`underwater` itself.

    Why: at 416x128 the (H, W, 3) float pipeline makes NumPy loop over 3-element rows and allocate
    ~0.6 MB temporaries per frame; plane by plane in two kept (H, W) buffers it takes about a
    quarter of the time.
    """

    def __init__(self, water: WaterType | str | Mapping, cfg: OpticsConfig | Mapping | None, height: int, width: int):
        self.water = load_water(water)
        self.cfg = OpticsConfig.from_mapping(cfg)
        self.shape = (int(height), int(width))
        self.effects = (self.cfg.forward_scatter > 0 and self.cfg.blur_sigma_px > 0) or self.cfg.marine_snow > 0 \
            or self.cfg.noise_std > 0
        self._nb = [np.float32(-b) for b in np.asarray(self.water.beta, np.float32)]
        self._A = [np.float32(a) for a in np.asarray(self.water.veiling_light, np.float32)]
        self._r = np.empty(self.shape, np.float32)
        self._t = np.empty(self.shape, np.float32)
        self._img = np.empty(self.shape, np.float32)

    def __call__(self, rgb_chw: np.ndarray, range_m: np.ndarray, out: np.ndarray, hit: np.ndarray | None = None,
                 rng: np.random.Generator | None = None) -> np.ndarray:
        """rgb_chw: (3, H, W) uint8, any strides (e.g. a view of PyBullet's RGBA buffer); range_m:
        (H, W) m (inf = nothing hit); hit: optional (H, W) bool, False = at infinity whatever the
        range; out: (3, H, W) uint8, returned."""
        if self.effects:
            img = underwater(np.moveaxis(rgb_chw, 0, -1), range_m, self.water, self.cfg, rng, hit=hit)["image"]
            out[...] = np.moveaxis(to_uint8(img), -1, 0)
            return out
        if rgb_chw.dtype != np.uint8:
            raise ValueError(f"optics: UnderwaterImager takes a uint8 image, got {rgb_chw.dtype} (fix: the render's uint8 RGB)")
        r, t, img = self._r, self._t, self._img
        np.copyto(r, range_m, casting="same_kind")
        if hit is not None:
            np.copyto(r, np.float32(np.inf), where=~np.asarray(hit, bool))
        for c in range(3):
            np.multiply(self._nb[c], r, out=t)     # t = exp(-beta r)
            np.exp(t, out=t)
            np.copyto(img, rgb_chw[c])             # J = rgb / 255
            img /= 255.0
            img -= self._A[c]                      # (J - A) t + A
            img *= t
            img += self._A[c]
            img *= 255.0                           # to_uint8 = rint; no clip needed: (J - A) t + A lies in
            np.rint(img, out=img)                  # [min(J, A), max(J, A)] up to rounding (-0.0 casts to 0)
            np.copyto(out[c], img, casting="unsafe")
        return out


def to_uint8(img: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(np.asarray(img) * 255.0), 0, 255).astype(np.uint8)


def underwater(rgb: np.ndarray, range_m: np.ndarray, water: WaterType | str | Mapping,
               cfg: OpticsConfig | Mapping | None = None, rng: np.random.Generator | None = None,
               hit: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Apply the water to a clean render.

    rgb: (H, W, 3) uint8 (or float in [0, 1]); range_m: (H, W) m; hit: optional (H, W) bool,
    pixels without a hit are at infinity. rng: needed only for noise / marine snow.
    Returns ``image`` (H, W, 3) float32 in [0, 1], ``transmission`` (H, W) float32 of the
    reference channel, ``transmission_rgb`` (H, W, 3) float32.
    """
    w = load_water(water)
    cfg = OpticsConfig.from_mapping(cfg)
    J = np.asarray(rgb)
    J = J.astype(np.float32) / 255.0 if J.dtype == np.uint8 else J.astype(np.float32)
    r = np.asarray(range_m, np.float32)
    if hit is not None:
        r = np.where(hit, r, np.float32(np.inf))
    t = transmission(r, w.beta)
    A = np.asarray(w.veiling_light, np.float32)
    if cfg.forward_scatter > 0 and cfg.blur_sigma_px > 0:
        direct = J * t
        wb = 1.0 - np.exp(-np.float32(cfg.forward_scatter) * np.where(np.isfinite(r), r, 0.0))[..., None]
        direct += wb * (gaussian_blur(direct, cfg.blur_sigma_px) - direct)
        img = direct + A * (1.0 - t)
    else:   # (J - A) t + A, in place: the same formula in three passes, channel by channel (see transmission)
        img = np.empty_like(J)
        for c in range(3):
            np.subtract(J[..., c], A[c], out=img[..., c])
        img *= t
        for c in range(3):
            img[..., c] += A[c]
    if cfg.marine_snow > 0 or cfg.noise_std > 0:
        if rng is None:
            raise ValueError("optics: marine_snow/noise_std need a seeded rng (fix: pass rng=np.random.default_rng(seed))")
        img = add_marine_snow(img, cfg.marine_snow, rng, cfg.snow_radius_px, cfg.snow_brightness)
        if cfg.noise_std > 0:
            img = img + rng.normal(0.0, cfg.noise_std, img.shape).astype(np.float32)
        img = np.clip(img, 0.0, 1.0)
    return {"image": img.astype(np.float32, copy=False), "transmission": t[..., CHANNELS[cfg.reference_channel]],
            "transmission_rgb": t}
