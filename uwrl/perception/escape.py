"""Direction of escape of seed 001 (§C.1, eq. 8) from a transmission map.

A rectangle the size of the vehicle's silhouette in the image slides over the transmission map;
the preferred window is the one with the **lowest** mean transmission: t = exp(-β·d) falls with
distance, so the lowest mean t is the farthest free space (``d_i = argmin(S_p * t)``). The
direction is that window's centre in pixels (x right, y down).

Invalid (seed: "the direction of escape could be not valid ... set the pitch angle to an upward
direction"): no window's mean t is at or below ``max_mean_transmission`` (everything is near), so
the result says ``pitch_up``. A valid direction is averaged with the previous valid one
(:class:`EscapeFilter`) "to avoid sudden changes and to smooth the vehicle motion".
Ties (e.g. a uniformly clear view) go to the window nearest the image centre.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
import torch
import torch.nn.functional as F

__all__ = ["Escape", "direction_of_escape", "EscapeFilter", "window_pixels", "window_means", "relative_depth"]


@dataclass
class Escape:
    valid: bool
    x: Optional[float]             # window centre, pixels (None when invalid)
    y: Optional[float]
    mean_t: float                  # the best (lowest) window mean transmission
    box: Optional[tuple[int, int, int, int]]   # (x0, y0, w, h) of the chosen window
    pitch_up: bool                 # invalid → pitch/heave up

    @property
    def direction(self) -> Optional[tuple[float, float]]:
        return None if not self.valid else (self.x, self.y)


def window_pixels(image_hw: tuple[int, int], window_frac: tuple[float, float]) -> tuple[int, int]:
    """The silhouette window (h, w) in pixels from fractions of the image height and width."""
    return (max(1, round(image_hw[0] * window_frac[0])), max(1, round(image_hw[1] * window_frac[1])))


def _as_map(tmap) -> torch.Tensor:
    t = torch.as_tensor(np.asarray(tmap) if not isinstance(tmap, torch.Tensor) else tmap).detach().float()
    while t.dim() > 2:
        if t.shape[0] != 1:
            raise ValueError(f"direction_of_escape takes one (H, W) transmission map (got shape {tuple(t.shape)})")
        t = t[0]
    return t


def window_means(t: torch.Tensor, h: int, w: int) -> torch.Tensor:
    """Mean of every h x w window of ``t`` (H, W), indexed by its top-left pixel, from a summed-area
    table in float64: O(H W) whatever the window (avg_pool2d is O(H W h w): ~1 s for a 56x100
    silhouette on a 113x401 map)."""
    S = F.pad(t.double().cumsum(0).cumsum(1), (1, 0, 1, 0))
    return (S[h:, w:] - S[:-h, w:] - S[h:, :-w] + S[:-h, :-w]) / (h * w)


def direction_of_escape(tmap, window: tuple[int, int], max_mean_transmission: float = 0.5,
                        valid_mask=None) -> Escape:
    """``tmap`` (H, W) transmission in [0, 1]; ``window`` (h, w) px. ``valid_mask`` (H, W),
    optional: pixels outside it count as blocked (t = 1)."""
    t = _as_map(tmap)
    if valid_mask is not None:
        t = torch.where(torch.as_tensor(np.asarray(valid_mask), dtype=torch.bool), t, torch.ones_like(t))
    H, W = t.shape
    h, w = min(int(window[0]), H), min(int(window[1]), W)
    means = window_means(t, h, w)                                         # (H-h+1, W-w+1), top-left indexed
    best = float(means.min())
    if not math.isfinite(best) or best > max_mean_transmission:
        return Escape(False, None, None, best, None, True)
    ys, xs = torch.nonzero(means <= best + 1e-9, as_tuple=True)
    cx, cy = xs.double() + (w - 1) / 2, ys.double() + (h - 1) / 2
    k = int(torch.argmin((cx - (W - 1) / 2) ** 2 + (cy - (H - 1) / 2) ** 2))
    x0, y0 = int(xs[k]), int(ys[k])
    return Escape(True, float(cx[k]), float(cy[k]), best, (x0, y0, w, h), False)


class EscapeFilter:
    """Seed 001's smoothing: a valid direction is the average of the current and the previous
    valid one; an invalid frame keeps the previous and asks to pitch up."""

    def __init__(self, window: tuple[int, int], max_mean_transmission: float = 0.5):
        self.window = window
        self.max_mean_transmission = max_mean_transmission
        self.last: Optional[tuple[float, float]] = None

    def reset(self) -> None:
        self.last = None

    def __call__(self, tmap, valid_mask=None) -> Escape:
        e = direction_of_escape(tmap, self.window, self.max_mean_transmission, valid_mask)
        if not e.valid:
            return e
        cur = (e.x, e.y)
        x, y = cur if self.last is None else ((cur[0] + self.last[0]) / 2, (cur[1] + self.last[1]) / 2)
        self.last = cur
        return Escape(True, x, y, e.mean_t, e.box, False)


def relative_depth(t, beta: float, t_min: float = 1e-4):
    """``-ln t / β`` (m): range from transmission, for a water of attenuation β (1/m)."""
    if isinstance(t, torch.Tensor):
        return -torch.log(t.clamp(min=t_min)) / beta
    return -np.log(np.clip(t, t_min, None)) / beta
