"""Underwater image formation on top of a clean render (DESIGN.md §3.1), pure NumPy.

The revised model of Akkaynak & Treibitz ("A Revised Underwater Image Formation Model", CVPR 2018;
the form Sea-thru, CVPR 2019, and OceanSim use), per colour channel c (R, G, B), per pixel, in
linear light::

    I_c = J_c * exp(-K_d,c * z_p) * exp(-beta_D,c * r)  +  B_inf,c(z_cam) * (1 - exp(-beta_B,c * r))
    B_inf,c(z) = s_B * (b_c / c_c) * exp(-K_d,c * z)

``r``: the Euclidean distance along the pixel's ray (m, not the planar depth); ``J``: the clean
render decoded from sRGB to linear light (IEC 61966-2-1), i.e. the scene as lit by the sun just
below the surface; ``z_p``: the depth below the surface of the point the pixel sees (or the camera's
depth, ``irradiance: camera``; no dimming, ``irradiance: none``), so the scene's irradiance falls
with depth by the diffuse attenuation K_d; ``z_cam``: the camera's depth. The result is encoded back
to sRGB. beta_D (direct signal) and beta_B (backscatter) are separate per channel; a preset derives
both from the beam attenuation c = a + b (see ``conf/water/*.yaml`` and docs/underwater.md for the
sources and the conversion). The veiling light B_inf is b/c (the single-scattering albedo) times the
ambient light at the camera's depth, times ``s_B`` = :data:`BACKSCATTER_SCALE`.

Ground truth: ``transmission`` / ``transmission_rgb`` = exp(-beta_D r) (direct signal; reference
channel, default green, and all three), ``transmission_backscatter_rgb`` = exp(-beta_B r). A pixel
that hits nothing has range = inf, both transmissions 0 and I = B_inf (whatever beta, also 0).

Vehicle light (off by default, ``light_intensity`` > 0): a spot beside the camera aimed along the optical
axis adds E_L = I0 cos(theta)^p exp(-beta_D d) / d^2 to the scene's irradiance (d, theta: distance and
angle from the lamp; none outside its cone) and the light it scatters into each line of sight, a
ray-marched integral (:func:`vehicle_light`). Below ~20 m, where exp(-K_d z) has taken the sun, it is the
only light (``depth_offset`` sets the site's depth).

Optional effects, all off by default and applied in this order:
    * forward scatter (linear light): the direct signal is mixed with a Gaussian-blurred copy,
      weight ``1 - exp(-forward_scatter * range)`` on the blurred part (more blur farther away);
    * marine snow (display values): ``marine_snow`` bright specks per frame (seeded), each a small
      Gaussian blob of radius in ``snow_radius_px``;
    * sensor noise (display values): additive Gaussian, std ``noise_std`` (image units in [0, 1]).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from .mapping import dataclass_from_mapping

__all__ = ["WaterType", "OpticsConfig", "WATER_DIR", "available_waters", "load_water", "transmission",
           "underwater", "UnderwaterImager", "gaussian_blur", "add_marine_snow", "to_uint8", "CHANNELS",
           "srgb_to_linear", "linear_to_srgb", "srgb8_to_linear", "linear_to_srgb8", "BACKSCATTER_SCALE",
           "IRRADIANCE_MODES", "vehicle_light"]

WATER_DIR = Path(__file__).resolve().parents[2] / "conf" / "water"
CHANNELS = {"r": 0, "g": 1, "b": 2}
IRRADIANCE_MODES = ("point", "camera", "none")
# Estimate (the revised model leaves this camera/geometry factor free): isotropic single scattering gives
# a line of sight at infinity the radiance (b/c) E_o / (4 pi); a white Lambertian surface under the
# downwelling irradiance E_d has E_d / pi; with the scalar irradiance E_o ~ E_d / mu_d, mu_d ~ 0.8 (the
# mean cosine of downwelling light in the upper ocean, Mobley 1994 "Light and Water" ch. 1), the veiling
# light relative to a white object is (b/c) / (4 * 0.8) = 0.31 (b/c).
BACKSCATTER_SCALE = 0.31


# ---------------------------------------------------------------------------- sRGB <-> linear
def srgb_to_linear(v) -> np.ndarray:
    """IEC 61966-2-1 sRGB decoding of values in [0, 1] (float32)."""
    v = np.asarray(v, np.float32)
    return np.where(v <= 0.04045, v / np.float32(12.92), ((v + np.float32(0.055)) / np.float32(1.055)) ** np.float32(2.4))


def linear_to_srgb(v) -> np.ndarray:
    """IEC 61966-2-1 sRGB encoding of linear values in [0, 1] (float32)."""
    v = np.clip(np.asarray(v, np.float32), 0.0, 1.0)
    return np.where(v <= 0.0031308, v * np.float32(12.92),
                    np.float32(1.055) * v ** np.float32(1.0 / 2.4) - np.float32(0.055)).astype(np.float32)


_DECODE8 = srgb_to_linear(np.arange(256, dtype=np.float32) / 255.0).astype(np.float32)   # uint8 -> linear
_ENC_N = 65535      # linear light quantised to 1/65535 for the encoding table: < 0.03 DN anywhere
# the tail (255) takes values up to 2: J t + B (1 - t_B) <= J + B <= 1 + s_B, so no clipping pass is needed
_ENCODE8 = np.concatenate([np.rint(255.0 * linear_to_srgb(np.arange(_ENC_N + 1, dtype=np.float64) / _ENC_N)),
                           np.full(_ENC_N + 1, 255.0)]).astype(np.uint8)
_S = np.float32(_ENC_N)


def srgb8_to_linear(rgb8: np.ndarray) -> np.ndarray:
    """uint8 sRGB -> float32 linear light, exactly (a 256-entry table)."""
    return _DECODE8[np.asarray(rgb8, np.uint8)]


def _encode_scaled(x: np.ndarray, out: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """uint8 sRGB of x = linear light * 65535 (-0.5 <= x < 2 * 65535, modified in place): the table at
    floor(x + 0.5)."""
    x += np.float32(0.5)
    np.copyto(idx, x, casting="unsafe")
    return np.take(_ENCODE8, idx, out=out)


def linear_to_srgb8(lin: np.ndarray) -> np.ndarray:
    """float linear light in [0, 1] -> uint8 sRGB through a table on a 1/65535 grid (within 0.03 DN of the
    exact encoding; every uint8 value decodes and re-encodes to itself)."""
    x = np.clip(np.asarray(lin, np.float32), np.float32(0.0), np.float32(1.5)) * _S
    return _encode_scaled(x, np.empty(x.shape, np.uint8), np.empty(x.shape, np.int32))


# ---------------------------------------------------------------------------- water types
@dataclass(frozen=True, eq=False)
class WaterType:
    """A water's inherent optical properties per channel (R, G, B) and what the image model uses.

    ``a``, ``b``: absorption and scattering coefficients (1/m); ``K_d``: diffuse attenuation of
    downwelling irradiance (1/m); ``beta_D``, ``beta_B``: the direct and backscatter attenuation
    (1/m; default c = a + b each); ``backscatter_scale``: s_B of B_inf."""
    name: str
    a: np.ndarray
    b: np.ndarray
    K_d: np.ndarray
    beta_D: np.ndarray
    beta_B: np.ndarray
    backscatter_scale: float = BACKSCATTER_SCALE
    wavelengths_nm: tuple = (600, 525, 475)
    jerlov_type: str = ""
    source: str = ""

    @property
    def c(self) -> np.ndarray:
        """Beam attenuation c = a + b (1/m)."""
        return self.a + self.b

    @property
    def beta(self) -> np.ndarray:
        """The attenuation that defines ``transmission`` (= beta_D), e.g. for -ln t / beta as a range."""
        return self.beta_D

    def backscatter_inf(self, depth_m: float = 0.0) -> np.ndarray:
        """B_inf (3,) in linear light at ``depth_m`` below the surface: s_B (b / c) exp(-K_d depth)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            albedo = np.where(self.c > 0, self.b / self.c, 0.0)
        return (self.backscatter_scale * albedo * np.exp(-self.K_d * max(float(depth_m), 0.0))).astype(np.float64)

    @property
    def veiling_light(self) -> np.ndarray:
        """B_inf just below the surface, sRGB-encoded (display values in [0, 1]): the open-water colour a
        display-space model I = J t + A (1 - t) (seed 001's) takes as A."""
        return linear_to_srgb(self.backscatter_inf(0.0)).astype(np.float64)


@dataclass
class OpticsConfig:
    reference_channel: str = "g"     # channel whose direct t is the `transmission` output: r | g | b
    irradiance: str = "point"        # scene light falls by exp(-K_d z) with z of: point (each pixel's scene
                                     # point) | camera (the camera's depth) | none (the surface's light
                                     # everywhere, veiling light included)
    depth_offset: float = 0.0        # m, depth below the surface of NED z = 0 (the scenes' surface is z = 0)
    forward_scatter: float = 0.0     # 1/m; 0 = off
    blur_sigma_px: float = 1.5       # px, Gaussian of the forward-scattered part
    noise_std: float = 0.0           # additive Gaussian sensor noise, image units [0, 1]; 0 = off
    marine_snow: int = 0             # specks per frame; 0 = off
    snow_radius_px: tuple[float, float] = (0.5, 1.5)
    snow_brightness: tuple[float, float] = (0.3, 0.9)
    # vehicle light (off by default): one spot at ``light_offset`` in the camera's optical frame (x right,
    # y down, z forward, m), aimed along the optical axis; irradiance light_intensity * cos(theta)^light_exponent
    # / d^2 * exp(-beta_D d) at distance d and angle theta off its axis, none outside light_cone_deg
    light_intensity: float = 0.0     # irradiance at 1 m on the axis, in units of the sun's just below the surface
    light_offset: tuple[float, float, float] = (0.0, -0.2, 0.0)   # estimate: a lamp 0.2 m above the lens
    light_cone_deg: float = 60.0     # half-angle of the beam, degrees
    light_exponent: float = 1.0      # falloff across the beam, cos(theta)^exponent
    light_samples: int = 16          # points along each line of sight for the light's backscatter; 0 = none
    light_range: float = 20.0        # m, that integral ends here (or at the hit)
    light_phase: float = 0.0047      # sr^-1, the phase function toward the camera (scattering ~180 deg):
                                     # Petzold 1972 (SIO Ref. 72-78), coastal station HAOCE 11, beta(180 deg) /
                                     # b = 1.03e-3 / 0.219 (github.com/tishibashi-cpu/jerlov
                                     # jerlov/data/petzold1972_vsf.csv @05c8036, row 'HAOCE 11,180'); 1/(4 pi)
                                     # = 0.0796 would be isotropic

    def __post_init__(self) -> None:
        self.light_offset = tuple(float(v) for v in self.light_offset)
        if len(self.light_offset) != 3:
            raise ValueError(f"optics: light_offset takes 3 numbers (m, optical frame), got {self.light_offset}")
        if self.light_intensity < 0 or self.light_samples < 0 or self.light_range <= 0 or self.light_phase < 0 \
                or self.light_exponent < 0 or not 0 < self.light_cone_deg <= 90:
            raise ValueError("optics: light_intensity, light_samples, light_phase, light_exponent must be >= 0, "
                             "light_range > 0 and light_cone_deg in (0, 90] (fix: optics.light_intensity=0 turns it off)")
        self.snow_radius_px = tuple(float(v) for v in self.snow_radius_px)
        self.snow_brightness = tuple(float(v) for v in self.snow_brightness)
        if self.reference_channel not in CHANNELS:
            raise ValueError(f"optics: reference_channel must be r, g or b (got {self.reference_channel!r})")
        if self.irradiance not in IRRADIANCE_MODES:
            raise ValueError(f"optics: irradiance must be one of {', '.join(IRRADIANCE_MODES)} (got {self.irradiance!r}) "
                             "(fix: optics.irradiance=point)")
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


def _channels(d: Mapping[str, Any], key: str, where: str) -> np.ndarray:
    v = np.asarray(d[key], np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ValueError(f"{where}: {key} must be 3 finite numbers >= 0 (1/m, R G B), got {d[key]} "
                         f"(fix: see {WATER_DIR / 'coastal_1C.yaml'})")
    v.setflags(write=False)
    return v


def _water_from_mapping(d: Mapping[str, Any], where: str) -> WaterType:
    if "beta" in d or "veiling_light" in d:
        raise ValueError(f"{where}: 'beta'/'veiling_light' are the old model's keys (fix: give a, b and K_d "
                         f"[R, G, B] 1/m; beta_D/beta_B default to c = a + b)")
    for k in ("name", "a", "b", "K_d"):
        if k not in d:
            raise ValueError(f"{where}: missing '{k}' (fix: give name, a, b and K_d [R, G, B] 1/m)")
    a, b, kd = (_channels(d, k, where) for k in ("a", "b", "K_d"))
    c = a + b
    c.setflags(write=False)
    beta_D = _channels(d, "beta_D", where) if "beta_D" in d else c
    beta_B = _channels(d, "beta_B", where) if "beta_B" in d else c
    s = float(d.get("backscatter_scale", BACKSCATTER_SCALE))
    if not 0 <= s <= 1:
        raise ValueError(f"{where}: backscatter_scale must be in [0, 1] (got {s})")
    return WaterType(str(d["name"]), a, b, kd, beta_D, beta_B, s, tuple(d.get("wavelengths_nm", (600, 525, 475))),
                     str(d.get("jerlov_type", "")), str(d.get("source", "")))


def load_water(name: str | Path | Mapping[str, Any] | WaterType) -> WaterType:
    """A preset by name (``conf/water/<name>.yaml``), a YAML path, or a mapping with a, b, K_d."""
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
        raise ValueError(f"{p}: expected a mapping (fix: see {WATER_DIR / 'coastal_1C.yaml'})")
    return _water_from_mapping(d, str(p))


# ----------------------------------------------------------------------- image model
def _exp_neg(beta: float, r: np.ndarray, out: np.ndarray) -> np.ndarray:
    """out = exp(-beta r) (float32) with r = inf -> 0 also for beta = 0 (where -0 * inf would be NaN)."""
    if beta == 0.0:
        np.copyto(out, np.isfinite(r), casting="unsafe")
        return out
    np.multiply(np.float32(-beta), r, out=out)
    return np.exp(out, out=out)


def transmission(range_m: np.ndarray, beta) -> np.ndarray:
    """t = exp(-beta * range), (H, W) -> (H, W, 3) float32; range = inf gives 0 (for any beta)."""
    r = np.asarray(range_m, np.float32)
    t = np.empty(r.shape + (3,), np.float32)
    plane = np.empty(r.shape, np.float32)
    for c, bc in enumerate(np.asarray(beta, np.float64)):   # channel by channel: a last axis of 3 is ~4x slower
        t[..., c] = _exp_neg(float(bc), r, plane)
    return t


def gaussian_blur(img: np.ndarray, sigma: float, axes: tuple[int, int] = (0, 1)) -> np.ndarray:
    """Separable Gaussian blur of (H, W[, C]) float32 with edge replication (radius 3 sigma); ``axes``: the
    image's rows and columns (``(1, 2)`` for a channel-first stack)."""
    if sigma <= 0:
        return img
    rad = max(1, int(np.ceil(3.0 * sigma)))
    x = np.arange(-rad, rad + 1, dtype=np.float32)
    k = np.exp(-0.5 * (x / sigma) ** 2)
    k /= k.sum()
    out = np.asarray(img, np.float32)
    tmp = np.empty(out.shape, np.float32)
    for axis in axes:
        pad = [(0, 0)] * out.ndim
        pad[axis] = (rad, rad)
        padded = np.pad(out, pad, mode="edge")
        n = out.shape[axis]
        sl = [slice(None)] * out.ndim
        acc = np.zeros_like(out)
        for i, w in enumerate(k):
            sl[axis] = slice(i, i + n)
            acc += np.multiply(w, padded[tuple(sl)], out=tmp)
        out = acc
    return out


def add_marine_snow(img: np.ndarray, n: int, rng: np.random.Generator, radius_px=(0.5, 1.5),
                    brightness=(0.3, 0.9)) -> np.ndarray:
    """Blend n bright Gaussian specks (seeded by rng) over an (H, W, 3) float image in [0, 1]."""
    if n <= 0:
        return img
    alpha = _snow_alpha(img.shape[:2], n, rng, radius_px, brightness)
    return img + alpha[..., None] * (1.0 - img)


def _snow_alpha(shape, n: int, rng: np.random.Generator, radius_px, brightness) -> np.ndarray:
    """(H, W) float32 opacity of n specks drawn from rng (add_marine_snow's draws, in its order)."""
    H, W = shape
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
    return alpha


def _point_depth(r: np.ndarray, camera_depth: float, ray_down: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Depth below the surface of each pixel's scene point, >= 0: camera_depth + r * ray_down (a pixel at
    infinity looking level or up -> 0; looking down -> +inf)."""
    with np.errstate(invalid="ignore"):          # inf * 0 -> NaN, taken to 0 by fmax
        np.multiply(r, ray_down, out=out)
    out += np.float32(camera_depth)
    return np.fmax(out, np.float32(0.0), out=out)


def _depths(cfg: "OpticsConfig", camera_depth: float | None, ray_down) -> tuple[float, bool]:
    """(camera depth below the surface, whether each pixel's own depth is used)."""
    z = max(float(camera_depth or 0.0) + cfg.depth_offset, 0.0)
    return z, cfg.irradiance == "point" and ray_down is not None


def vehicle_light(range_m: np.ndarray, unit_rays: np.ndarray, water: WaterType, cfg: "OpticsConfig"):
    """The vehicle light's (E_L, B_L), each (H, W, 3) float32, in units of the sun's irradiance just below
    the surface: E_L = I0 beam(theta) exp(-beta_D d) / d^2 on the point each pixel sees (0 where nothing is
    hit; the surface is taken as facing the lamp: no normals here), and the light it scatters into the line
    of sight, B_L = int_0^s_end pi p b I0 beam exp(-beta_D d(s) - beta_B s) / d(s)^2 ds (p = light_phase;
    pi p b is the radiance relative to a white Lambertian surface's E / pi), s_end = min(range, light_range),
    by the midpoint rule on s = s_end x^2 (``light_samples`` points, dense near the lamp). beam(theta) =
    cos(theta)^light_exponent inside the cone, 0 outside; d(s)^2 = s^2 - 2 s (u . L) + |L|^2 for the
    pixel's unit ray u and the lamp's offset L, so each sample costs a few (H, W) planes."""
    f32 = np.float32
    I0 = f32(cfg.light_intensity)
    L = np.asarray(cfg.light_offset, np.float64)
    LL, Lz = f32(L @ L), f32(L[2])
    u = np.asarray(unit_rays, np.float32)
    uL = np.einsum("...i,i->...", u, L.astype(np.float32))
    uz = np.ascontiguousarray(u[..., 2])
    cone = f32(math.cos(math.radians(cfg.light_cone_deg)))
    bD, bB, b = ([float(x) for x in v] for v in (water.beta_D, water.beta_B, water.b))
    r = np.asarray(range_m, np.float32)
    finite = np.isfinite(r)

    def beam_over_d2(s):
        """beam(theta) / d^2 and d at distance s along every pixel's ray (s: (H, W))."""
        d2 = s - 2.0 * uL
        d2 *= s
        d2 += LL
        np.maximum(d2, f32(1e-12), out=d2)
        d = np.sqrt(d2)
        cos = s * uz
        cos -= Lz
        cos /= d
        if cfg.light_exponent == 0.0:
            w = (cos >= cone).astype(np.float32)
        else:
            w = np.where(cos >= cone, np.maximum(cos, f32(0.0)) ** f32(cfg.light_exponent), f32(0.0))
        w /= d2
        return w, d

    shape = r.shape + (3,)
    E = np.zeros(shape, np.float32)
    w, d = beam_over_d2(np.where(finite, r, f32(0.0)))
    w *= finite
    for c in range(3):
        E[..., c] = I0 * w * np.exp(f32(-bD[c]) * d)
    B = np.zeros(shape, np.float32)
    n = int(cfg.light_samples)
    if n > 0 and max(b) > 0:
        s_end = np.minimum(np.where(finite, r, f32(np.inf)), f32(cfg.light_range))
        for k in range(n):
            x = (k + 0.5) / n
            s = s_end * f32(x * x)
            w, d = beam_over_d2(s)
            w *= s_end * f32(2.0 * x / n)                   # ds
            for c in range(3):
                if b[c] > 0:
                    e = d * f32(-bD[c])
                    e -= f32(bB[c]) * s
                    np.exp(e, out=e)
                    e *= w
                    B[..., c] += e
        for c in range(3):
            B[..., c] *= f32(math.pi * cfg.light_phase * b[c]) * I0
    return E, B


class _Composer:
    """The image model plane by plane into kept (H, W) buffers: the one implementation behind
    :func:`underwater` (without forward scatter) and :class:`UnderwaterImager`, so both give the same
    numbers. Works in linear light scaled by 65535 (the encoding table's grid).

    Why planes: at 416x128 an (H, W, 3) float pipeline makes NumPy loop over 3-element rows and allocate
    ~0.6 MB temporaries per frame; plane by plane it takes a fraction of that."""

    def __init__(self, water: WaterType, cfg: "OpticsConfig", shape: tuple[int, int]):
        self.water, self.cfg, self.shape = water, cfg, shape
        self._bD = [float(v) for v in water.beta_D]
        self._bB = [float(v) for v in water.beta_B]
        self._kd = [float(v) for v in water.K_d] if cfg.irradiance != "none" else [0.0, 0.0, 0.0]
        self._r, self._t, self._tb, self._img, self._z, self._lit = (np.empty(shape, np.float32) for _ in range(6))
        self._idx = np.empty(shape, np.int32)
        self._dec_s = _DECODE8 * _S                                     # J * 65535 per uint8 value
        # the usual case (irradiance point, every K_d, beta_D, beta_B > 0) takes all three channels in
        # one pass of each operation: the same float32 operations on (3, H, W) stacks, ~3x fewer calls
        self._stacked = (cfg.irradiance == "point" and min(self._kd) > 0.0 and min(self._bD) > 0.0
                         and min(self._bB) > 0.0)
        if self._stacked:
            col = lambda v: np.asarray(v, np.float32).reshape(3, 1, 1)   # noqa: E731
            self._nbD, self._nbB, self._nkd = col([-v for v in self._bD]), col([-v for v in self._bB]), \
                col([-v for v in self._kd])
            self._t3, self._tb3, self._img3 = (np.empty((3,) + tuple(shape), np.float32) for _ in range(3))
            self._u8 = np.empty((3,) + tuple(shape), np.uint8)
            self._idx3 = np.empty((3,) + tuple(shape), np.int32)
        self._B_key, self._B = None, None

    def __call__(self, planes, range_m: np.ndarray, out: np.ndarray, hit=None, camera_depth: float | None = None,
                 ray_down: np.ndarray | None = None, linear_out: np.ndarray | None = None) -> np.ndarray:
        """planes: three (H, W) uint8 sRGB planes (any strides); range_m: (H, W) m, inf = nothing hit; out:
        (3, H, W) uint8; linear_out: optional (H, W, 3) float32 for the linear image before encoding."""
        r, t, tb, img, zp, lit, idx = self._r, self._t, self._tb, self._img, self._z, self._lit, self._idx
        np.copyto(r, range_m, casting="same_kind")
        if hit is not None:
            np.copyto(r, np.float32(np.inf), where=~np.asarray(hit, bool))
        z_cam, per_point = _depths(self.cfg, camera_depth, ray_down)
        if per_point:
            _point_depth(r, z_cam, ray_down, zp)
        zB = z_cam if self.cfg.irradiance != "none" else 0.0
        if zB != self._B_key:                           # B_inf changes with the camera's depth only
            self._B_key, self._B = zB, self.water.backscatter_inf(zB)
        B = self._B
        if per_point and self._stacked:
            return self._stacked_point(planes, r, zp, B, out, linear_out)
        for c in range(3):
            kd, bD, bB = self._kd[c], self._bD[c], self._bB[c]
            BS = np.float32(B[c]) * _S
            point = per_point and kd > 0.0
            dim = np.float32(1.0) if point or kd == 0.0 else np.float32(np.exp(-kd * z_cam))
            if point:                                   # t = exp(-beta_D r - K_d z_p): direct signal and dimming
                if bD == 0.0:
                    _exp_neg(0.0, r, t)
                    np.multiply(zp, np.float32(-kd), out=lit)
                    t *= np.exp(lit, out=lit)
                else:
                    np.multiply(r, np.float32(-bD), out=t)
                    np.multiply(zp, np.float32(-kd), out=lit)
                    t += lit
                    np.exp(t, out=t)
            else:
                _exp_neg(bD, r, t)
            if not point and bB == bD:                  # (J dim - B) t + B, the table holding (J dim - B) 65535
                np.take(self._dec_s * dim - BS, planes[c], out=img)
                img *= t
                img += BS
            else:                                       # J' t + B (1 - t_B)
                np.take(self._dec_s * dim, planes[c], out=img)
                img *= t
                _exp_neg(bB, r, tb)
                np.multiply(tb, -BS, out=tb)
                tb += BS
                img += tb
            if linear_out is not None:
                np.divide(img, _S, out=linear_out[..., c])
            _encode_scaled(img, out[c], idx)
        return out

    def _stacked_point(self, planes, r, zp, B, out, linear_out):
        """The per-channel loop's ``point`` branch (K_d, beta_D, beta_B > 0) on (3, H, W) stacks: the same
        float32 operations in the same order, so the same bits."""
        import cv2

        t, tb, img, u8 = self._t3, self._tb3, self._img3, self._u8
        H, W = self.shape
        BS = np.asarray([np.float32(B[c]) * _S for c in range(3)], np.float32).reshape(3, 1, 1)
        np.multiply(r, self._nbD, out=t)                # t = exp(-beta_D r - K_d z_p)
        np.multiply(zp, self._nkd, out=tb)
        t += tb
        np.exp(t, out=t)
        np.copyto(u8, planes)                           # J * 65535 through the 256-entry table
        cv2.LUT(u8.reshape(3 * H, W), self._dec_s, dst=img.reshape(3 * H, W))
        img *= t
        np.multiply(self._nbB, r, out=tb)               # B (1 - t_B) = t_B (-B) + B
        np.exp(tb, out=tb)
        np.multiply(tb, -BS, out=tb)
        tb += BS
        img += tb
        if linear_out is not None:
            for c in range(3):
                np.divide(img[c], _S, out=linear_out[..., c])
        return _encode_scaled(img, out, self._idx3)


class UnderwaterImager:
    """:func:`underwater`'s image as uint8 for one image size, channel-first and into reused arrays: what
    a camera env needs each frame. Same numbers as ``to_uint8(underwater(...)["image"])`` (tested); with
    blur, noise or snow on it calls :func:`underwater` itself."""

    def __init__(self, water: WaterType | str | Mapping, cfg: OpticsConfig | Mapping | None, height: int, width: int):
        self.water = load_water(water)
        self.cfg = OpticsConfig.from_mapping(cfg)
        self.shape = (int(height), int(width))
        self.effects = (self.cfg.forward_scatter > 0 and self.cfg.blur_sigma_px > 0) or self.cfg.marine_snow > 0 \
            or self.cfg.noise_std > 0 or self.cfg.light_intensity > 0
        self._compose = _Composer(self.water, self.cfg, self.shape)

    def __call__(self, rgb_chw: np.ndarray, range_m: np.ndarray, out: np.ndarray, hit: np.ndarray | None = None,
                 rng: np.random.Generator | None = None, camera_depth: float | None = None,
                 ray_down: np.ndarray | None = None, unit_rays: np.ndarray | None = None) -> np.ndarray:
        """rgb_chw: (3, H, W) uint8 sRGB, any strides (e.g. a view of PyBullet's RGBA buffer); range_m:
        (H, W) m (inf = nothing hit); hit: optional (H, W) bool, False = at infinity whatever the range;
        camera_depth: NED z of the camera (m); ray_down: (H, W) NED-down component of each pixel's unit
        ray (``Camera.ray_down``); unit_rays: (H, W, 3) optical-frame unit rays (``Camera.unit_rays``, needed
        with the vehicle light); out: (3, H, W) uint8, returned."""
        if self.effects and self.cfg.light_intensity == 0 and self._compose._stacked and ray_down is not None:
            return self._effects_stacked(rgb_chw, range_m, out, hit, rng, camera_depth, ray_down)
        if self.effects:
            img = underwater(np.moveaxis(rgb_chw, 0, -1), range_m, self.water, self.cfg, rng, hit=hit,
                             camera_depth=camera_depth, ray_down=ray_down, unit_rays=unit_rays)["image"]
            out[...] = np.moveaxis(to_uint8(img), -1, 0)
            return out
        if rgb_chw.dtype != np.uint8:
            raise ValueError(f"optics: UnderwaterImager takes a uint8 image, got {rgb_chw.dtype} (fix: the render's uint8 RGB)")
        return self._compose(rgb_chw, range_m, out, hit, camera_depth, ray_down)


    def _effects_stacked(self, planes, range_m, out, hit, rng, camera_depth, ray_down) -> np.ndarray:
        """:func:`underwater`'s forward scatter, snow and noise (no vehicle light; irradiance point, every
        coefficient > 0) on (3, H, W) stacks: the same float32 operations in the same order and the same
        draws, so the same bits, without (H, W, 3) broadcasts and the per-channel transmission copies."""
        import cv2

        cfg, cp = self.cfg, self._compose
        H, W = self.shape
        f32 = np.float32
        if cfg.forward_scatter > 0 and cfg.blur_sigma_px > 0:
            r = np.asarray(range_m, f32)
            if hit is not None:
                r = np.where(hit, r, f32(np.inf))
            z_cam, _ = _depths(cfg, camera_depth, ray_down)
            t, tb, J = cp._t3, cp._tb3, cp._img3
            np.multiply(cp._nbD, r, out=t)
            np.exp(t, out=t)
            np.multiply(cp._nbB, r, out=tb)
            np.exp(tb, out=tb)
            np.copyto(cp._u8, planes)
            cv2.LUT(cp._u8.reshape(3 * H, W), _DECODE8, dst=J.reshape(3 * H, W))
            zp = _point_depth(r, z_cam, np.asarray(ray_down, f32), cp._z)
            dimming = np.multiply(cp._nkd, zp)
            J *= np.exp(dimming, out=dimming)
            B = np.asarray(self.water.backscatter_inf(z_cam), f32).reshape(3, 1, 1)
            back = np.subtract(1.0, tb, out=tb)
            np.multiply(B, back, out=back)
            direct = J * t
            wb = 1.0 - np.exp(-f32(cfg.forward_scatter) * np.where(np.isfinite(r), r, 0.0))
            blurred = gaussian_blur(direct, cfg.blur_sigma_px, axes=(1, 2))
            blurred -= direct
            blurred *= wb
            direct += blurred
            direct += back
            np.clip(direct, f32(0.0), f32(1.5), out=direct)
            direct *= _S
            img8 = _encode_scaled(direct, np.empty((3, H, W), np.uint8), cp._idx3)
        else:
            img8 = cp(planes, range_m, np.empty((3, H, W), np.uint8), hit, camera_depth, ray_down)
        img = img8.astype(f32) / f32(255.0)
        if cfg.marine_snow > 0 or cfg.noise_std > 0:
            if rng is None:
                raise ValueError("optics: marine_snow/noise_std need a seeded rng (fix: pass rng=np.random.default_rng(seed))")
            if cfg.marine_snow > 0:
                alpha = _snow_alpha((H, W), cfg.marine_snow, rng, cfg.snow_radius_px, cfg.snow_brightness)
                img = img + alpha * (1.0 - img)
            if cfg.noise_std > 0:      # drawn (H, W, 3) as underwater() draws them
                img += np.moveaxis(rng.normal(0.0, cfg.noise_std, (H, W, 3)).astype(f32), -1, 0)
            np.clip(img, 0.0, 1.0, out=img)
        img *= 255.0
        np.rint(img, out=img)
        np.clip(img, 0, 255, out=img)
        np.copyto(out, img, casting="unsafe")
        return out


def to_uint8(img: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(np.asarray(img) * 255.0), 0, 255).astype(np.uint8)


def underwater(rgb: np.ndarray, range_m: np.ndarray, water: WaterType | str | Mapping,
               cfg: OpticsConfig | Mapping | None = None, rng: np.random.Generator | None = None,
               hit: np.ndarray | None = None, camera_depth: float | None = None,
               ray_down: np.ndarray | None = None, unit_rays: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Apply the water to a clean render.

    rgb: (H, W, 3) uint8 sRGB (or float sRGB in [0, 1], quantised to uint8 first); range_m: (H, W) m;
    hit: optional (H, W) bool, pixels without a hit are at infinity; camera_depth: the camera's NED z
    (m; None = at the surface); ray_down: (H, W) NED-down component of each pixel's unit ray
    (``Camera.ray_down``; None: the camera's depth stands in for every point); unit_rays: (H, W, 3) unit
    rays in the optical frame (``Camera.unit_rays``; needed only with the vehicle light). rng: needed only
    for noise / marine snow. Returns ``image`` (H, W, 3) float32 sRGB in [0, 1] (multiples of 1/255 without
    noise and snow), ``image_linear`` (H, W, 3) float32 before encoding, ``transmission`` (H, W) float32
    of the reference channel, ``transmission_rgb`` and ``transmission_backscatter_rgb`` (H, W, 3)."""
    w = load_water(water)
    cfg = OpticsConfig.from_mapping(cfg)
    rgb8 = np.asarray(rgb)
    if rgb8.dtype != np.uint8:
        rgb8 = to_uint8(rgb8)
    r = np.asarray(range_m, np.float32)
    if hit is not None:
        r = np.where(hit, r, np.float32(np.inf))
    t = transmission(r, w.beta_D)
    tb = transmission(r, w.beta_B)
    H, W = r.shape
    if (cfg.forward_scatter > 0 and cfg.blur_sigma_px > 0) or cfg.light_intensity > 0:
        z_cam, per_point = _depths(cfg, camera_depth, ray_down)
        J = srgb8_to_linear(rgb8)
        K = np.asarray(w.K_d, np.float32) if cfg.irradiance != "none" else np.zeros(3, np.float32)
        if per_point:
            zp = _point_depth(r, z_cam, np.asarray(ray_down, np.float32), np.empty(r.shape, np.float32))
            with np.errstate(invalid="ignore"):      # K = 0 at a point at infinity: 0 * inf, masked
                J = J * np.exp(np.where(K > 0, -K * zp[..., None], np.float32(0.0)))
        else:
            J = J * np.exp(-K * np.float32(z_cam))
        back = np.asarray(w.backscatter_inf(z_cam if cfg.irradiance != "none" else 0.0), np.float32) * (1.0 - tb)
        if cfg.light_intensity > 0:
            if unit_rays is None:
                raise ValueError("optics: the vehicle light needs the camera's rays (fix: pass unit_rays=camera.unit_rays)")
            E_L, B_L = vehicle_light(r, np.asarray(unit_rays, np.float32), w, cfg)
            J = J + srgb8_to_linear(rgb8) * E_L
            back = back + B_L
        direct = J * t
        if cfg.forward_scatter > 0 and cfg.blur_sigma_px > 0:
            wb = 1.0 - np.exp(-np.float32(cfg.forward_scatter) * np.where(np.isfinite(r), r, 0.0))[..., None]
            direct += wb * (gaussian_blur(direct, cfg.blur_sigma_px) - direct)
        lin = (direct + back).astype(np.float32)
        img8 = linear_to_srgb8(lin)
    else:
        lin = np.empty((H, W, 3), np.float32)
        img8 = np.empty((3, H, W), np.uint8)
        _Composer(w, cfg, (H, W))(np.moveaxis(rgb8, -1, 0), r, img8, None, camera_depth, ray_down, linear_out=lin)
        img8 = np.moveaxis(img8, 0, -1)
    img = img8.astype(np.float32) / np.float32(255.0)
    if cfg.marine_snow > 0 or cfg.noise_std > 0:
        if rng is None:
            raise ValueError("optics: marine_snow/noise_std need a seeded rng (fix: pass rng=np.random.default_rng(seed))")
        img = add_marine_snow(img, cfg.marine_snow, rng, cfg.snow_radius_px, cfg.snow_brightness)
        if cfg.noise_std > 0:
            img = img + rng.normal(0.0, cfg.noise_std, img.shape).astype(np.float32)
        img = np.clip(img, 0.0, 1.0)
    return {"image": np.ascontiguousarray(img, np.float32), "image_linear": lin,
            "transmission": t[..., CHANNELS[cfg.reference_channel]], "transmission_rgb": t,
            "transmission_backscatter_rgb": tb}
