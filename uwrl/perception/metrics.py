"""Depth and transmission metrics (issue 4, DESIGN.md §4 and §7).

Depth: Monodepth2's ``compute_errors`` (Godard et al., ICCV 2019, ``evaluate_depth.py``), plus
``log10`` (the mean absolute log10 error of seed 003 / Eigen et al.), per image, then the mean
over images. Per image:

1. pixels with geometry and inside the range: gt finite and ``min_depth < gt < max_depth``
   (``max_depth`` is the cap; report it beside the figures);
2. scaling of the prediction on those pixels: ``"median"`` (monocular models: ``pred *=
   median(gt) / median(pred)``, the standard protocol), ``"none"`` (stereo-trained or supervised
   models, metric), or a number (a monocular model's fixed scale from the training split, the
   one its closed loop uses);
3. the scaled prediction is clipped to ``[min_depth, max_depth]`` (as Monodepth2 does);
4. with ``r = max(gt / pred, pred / gt)``::

       abs_rel = mean(|gt - pred| / gt)          (ARD)
       sq_rel  = mean((gt - pred)^2 / gt)        (SRD)
       rmse    = sqrt(mean((gt - pred)^2))
       rmse_log = sqrt(mean((ln gt - ln pred)^2))
       log10   = mean(|log10 gt - log10 pred|)
       a1, a2, a3 = mean(r < 1.25), mean(r < 1.25^2), mean(r < 1.25^3)

Transmission: mean absolute error over pixels with geometry, per water type (pixel-weighted
within each water type; ``all`` pools every pixel).

Inputs are NumPy arrays or torch tensors (any leading shape for one image, e.g. (1, H, W));
everything is computed in float64.
"""
from __future__ import annotations

from typing import Any, Iterable, Sequence

import numpy as np

__all__ = ["DEPTH_METRICS", "compute_errors", "depth_errors", "DepthEvaluator", "TransmissionEvaluator",
           "transmission_mae", "fixed_scale"]

DEPTH_METRICS = ("abs_rel", "sq_rel", "rmse", "rmse_log", "log10", "a1", "a2", "a3")


def _np(x: Any) -> np.ndarray:
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.asarray(x, np.float64)


def compute_errors(gt, pred) -> dict[str, float]:
    """Monodepth2's errors (plus log10) between matching 1-D arrays of valid depths (m, > 0)."""
    gt, pred = _np(gt).ravel(), _np(pred).ravel()
    if gt.shape != pred.shape or gt.size == 0:
        raise ValueError(f"compute_errors: need two non-empty arrays of one shape (got {gt.shape}, {pred.shape})")
    thresh = np.maximum(gt / pred, pred / gt)
    return {
        "abs_rel": float(np.mean(np.abs(gt - pred) / gt)),
        "sq_rel": float(np.mean((gt - pred) ** 2 / gt)),
        "rmse": float(np.sqrt(np.mean((gt - pred) ** 2))),
        "rmse_log": float(np.sqrt(np.mean((np.log(gt) - np.log(pred)) ** 2))),
        "log10": float(np.mean(np.abs(np.log10(gt) - np.log10(pred)))),
        "a1": float(np.mean(thresh < 1.25)),
        "a2": float(np.mean(thresh < 1.25 ** 2)),
        "a3": float(np.mean(thresh < 1.25 ** 3)),
    }


def _check_scaling(scaling) -> None:
    if isinstance(scaling, str):
        if scaling not in ("median", "none"):
            raise ValueError(f"depth metrics: scaling must be 'median', 'none' or a positive number (got {scaling!r}) "
                             f"(fix: median for monocular, none for stereo / supervised models)")
    elif not (isinstance(scaling, (int, float)) and np.isfinite(scaling) and scaling > 0):
        raise ValueError(f"depth metrics: a fixed scale must be a finite number > 0 (got {scaling!r})")


def depth_errors(gt, pred, min_depth: float = 0.1, max_depth: float = 20.0, scaling: str | float = "median",
                 mask=None) -> dict[str, float] | None:
    """Errors of one image (see the module docstring); None when no pixel qualifies.

    Also returns ``scale`` (the factor applied) and ``pixels`` (how many were scored). ``mask``:
    an optional extra boolean mask of pixels to score (e.g. a crop)."""
    _check_scaling(scaling)
    if not 0 <= min_depth < max_depth:
        raise ValueError(f"depth metrics: need 0 <= min_depth < max_depth (got {min_depth}, {max_depth})")
    gt, pred = _np(gt), _np(pred)
    if gt.shape != pred.shape:
        raise ValueError(f"depth metrics: gt {gt.shape} and prediction {pred.shape} differ in shape "
                         f"(fix: resize the prediction to the ground truth's size)")
    valid = np.isfinite(gt) & (gt > min_depth) & (gt < max_depth)
    if mask is not None:
        valid &= np.asarray(_np(mask), bool)
    if not valid.any():
        return None
    g, p = gt[valid], pred[valid]
    if not np.all(np.isfinite(p)):
        raise ValueError("depth metrics: the prediction has NaN/Inf on scored pixels (fix: check the model output)")
    if scaling == "median":
        scale = float(np.median(g) / np.median(p)) if np.median(p) > 0 else float("nan")
        if not np.isfinite(scale):
            raise ValueError("depth metrics: median scaling needs a positive median prediction (fix: check the model output)")
    elif scaling == "none":
        scale = 1.0
    else:
        scale = float(scaling)
    p = np.clip(p * scale, min_depth if min_depth > 0 else 1e-6, max_depth)
    out = compute_errors(g, p)
    out["scale"] = scale
    out["pixels"] = int(valid.sum())
    return out


def fixed_scale(ratios: Iterable[float]) -> float:
    """A monocular model's fixed scale: the median of its per-image median ratios on the training split."""
    r = np.asarray(list(ratios), np.float64)
    if r.size == 0 or not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise ValueError("fixed_scale: needs finite positive per-image ratios (fix: evaluate with scaling='median' first)")
    return float(np.median(r))


class DepthEvaluator:
    """Accumulates per-image errors; ``result()`` gives their means over images.

    ``update(gt, pred)`` takes one image or a batch (leading dimension = images, e.g. (B, 1, H, W)).
    """

    def __init__(self, min_depth: float = 0.1, max_depth: float = 20.0, scaling: str | float = "median"):
        _check_scaling(scaling)
        self.min_depth, self.max_depth, self.scaling = float(min_depth), float(max_depth), scaling
        self.rows: list[dict[str, float]] = []
        self.skipped = 0

    def update(self, gt, pred, batched: bool = True, groups: Sequence[str] | None = None) -> None:
        """``groups``: a label per image (e.g. its water type), for ``result(group=...)``."""
        gt, pred = _np(gt), _np(pred)
        if not batched or gt.ndim <= 2:
            gt, pred = gt[None], pred[None]
        groups = list(groups) if groups is not None else [None] * len(gt)
        for g, p, label in zip(gt, pred, groups):
            row = depth_errors(g, p, self.min_depth, self.max_depth, self.scaling)
            if row is None:
                self.skipped += 1
            else:
                self.rows.append({**row, "group": label})

    @property
    def groups(self) -> list[str]:
        return sorted({r["group"] for r in self.rows if r["group"] is not None})

    @property
    def ratios(self) -> list[float]:
        return [r["scale"] for r in self.rows]

    def result(self, group: str | None = None) -> dict[str, Any]:
        """Means over the images (of ``group`` only, when given)."""
        rows = [r for r in self.rows if group is None or r["group"] == group]
        if not rows:
            raise ValueError(f"depth metrics: no image{f' of {group}' if group else ''} had pixels with depth in "
                             f"({self.min_depth}, {self.max_depth}) m (fix: check the ground truth or the depth range)")
        out: dict[str, Any] = {k: float(np.mean([r[k] for r in rows])) for k in DEPTH_METRICS}
        out.update({"images": len(rows), "skipped_images": self.skipped if group is None else None,
                    "scaling": self.scaling if isinstance(self.scaling, str) else f"fixed {self.scaling:g}",
                    "depth_range_m": [self.min_depth, self.max_depth]})
        if self.scaling == "median":
            r = np.asarray([x["scale"] for x in rows])
            out["median_ratio"] = float(np.median(r))
            out["ratio_std_over_median"] = float(np.std(r / np.median(r)))
        return out


def transmission_mae(pred, gt, mask) -> tuple[float, int]:
    """(sum of |pred - gt|, pixel count) over ``mask`` (pixels with geometry) for arrays of one shape."""
    pred, gt, mask = _np(pred), _np(gt), np.asarray(_np(mask), bool)
    if not pred.shape == gt.shape == mask.shape:
        raise ValueError(f"transmission MAE: prediction {pred.shape}, ground truth {gt.shape} and mask {mask.shape} "
                         f"differ (fix: crop the ground truth and mask to the prediction's valid region)")
    n = int(mask.sum())
    return float(np.abs(pred[mask] - gt[mask]).sum()), n


class TransmissionEvaluator:
    """Transmission MAE over pixels with geometry, per water type.

    ``update(pred, gt, mask, water)``: one image (or a batch with ``water`` a list of names)."""

    def __init__(self):
        self.sums: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def update(self, pred, gt, mask, water: str | list[str]) -> None:
        pred, gt, mask = _np(pred), _np(gt), _np(mask)
        if isinstance(water, str):
            pred, gt, mask, water = pred[None], gt[None], mask[None], [water]
        if len(water) != len(pred):
            raise ValueError(f"transmission MAE: {len(pred)} images but {len(water)} water names (fix: one per image)")
        for p, g, m, w in zip(pred, gt, mask, water):
            s, n = transmission_mae(p, g, m)
            self.sums[w] = self.sums.get(w, 0.0) + s
            self.counts[w] = self.counts.get(w, 0) + n

    def result(self) -> dict[str, Any]:
        total = sum(self.counts.values())
        if total == 0:
            raise ValueError("transmission MAE: no pixel with geometry was scored (fix: check the mask)")
        per = {w: self.sums[w] / self.counts[w] for w in sorted(self.sums) if self.counts[w] > 0}
        return {"mae": sum(self.sums.values()) / total, "per_water": per, "pixels": dict(self.counts)}
