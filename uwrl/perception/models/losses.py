"""Image losses the depth models share: SSIM, the photometric error, edge-aware smoothness and
the image-gradient loss. All maps are (B, C, H, W); per-pixel errors come back as (B, 1, H, W).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = ["ssim", "dssim", "photometric_error", "edge_aware_smoothness", "gradient_loss"]

_C1 = 0.01 ** 2
_C2 = 0.03 ** 2


def ssim(x: Tensor, y: Tensor, data_range: float = 1.0) -> Tensor:
    """Per-pixel SSIM over 3×3 windows (mean filter, reflection padding; Monodepth/Monodepth2's
    form), for values in ``[0, data_range]``. Same shape as the inputs."""
    c1, c2 = _C1 * data_range ** 2, _C2 * data_range ** 2
    x = F.pad(x, (1, 1, 1, 1), mode="reflect")
    y = F.pad(y, (1, 1, 1, 1), mode="reflect")
    mu_x = F.avg_pool2d(x, 3, 1)
    mu_y = F.avg_pool2d(y, 3, 1)
    sigma_x = F.avg_pool2d(x * x, 3, 1) - mu_x ** 2
    sigma_y = F.avg_pool2d(y * y, 3, 1) - mu_y ** 2
    sigma_xy = F.avg_pool2d(x * y, 3, 1) - mu_x * mu_y
    num = (2 * mu_x * mu_y + c1) * (2 * sigma_xy + c2)
    den = (mu_x ** 2 + mu_y ** 2 + c1) * (sigma_x + sigma_y + c2)
    return num / den


def dssim(x: Tensor, y: Tensor, data_range: float = 1.0) -> Tensor:
    """Structural dissimilarity ``clamp((1 - SSIM) / 2, 0, 1)`` per pixel."""
    return torch.clamp((1 - ssim(x, y, data_range)) / 2, 0, 1)


def photometric_error(pred: Tensor, target: Tensor, l1_weight: float, ssim_weight: float) -> Tensor:
    """``l1_weight·|pred - target| + ssim_weight·(1 - SSIM)/2``, channel-mean, (B, 1, H, W)."""
    l1 = (pred - target).abs().mean(1, keepdim=True)
    if ssim_weight == 0:
        return l1_weight * l1
    return l1_weight * l1 + ssim_weight * dssim(pred, target).mean(1, keepdim=True)


def edge_aware_smoothness(disp: Tensor, image: Tensor) -> Tensor:
    """``mean |∂x d|·exp(-|∂x I|) + mean |∂y d|·exp(-|∂y I|)`` (seed 000 eq. 3; image gradients
    are channel means). ``image`` is resized to ``disp``'s size if needed."""
    if image.shape[-2:] != disp.shape[-2:]:
        image = F.interpolate(image, size=disp.shape[-2:], mode="area")
    dx_d = (disp[..., :, :-1] - disp[..., :, 1:]).abs()
    dy_d = (disp[..., :-1, :] - disp[..., 1:, :]).abs()
    dx_i = (image[..., :, :-1] - image[..., :, 1:]).abs().mean(1, keepdim=True)
    dy_i = (image[..., :-1, :] - image[..., 1:, :]).abs().mean(1, keepdim=True)
    return (dx_d * torch.exp(-dx_i)).mean() + (dy_d * torch.exp(-dy_i)).mean()


def _masked_mean(x: Tensor, mask: Tensor | None) -> Tensor:
    if mask is None:
        return x.mean()
    m = mask.to(x.dtype).expand_as(x)
    return (x * m).sum() / m.sum().clamp(min=1.0)


def gradient_loss(pred: Tensor, target: Tensor, mask: Tensor | None = None) -> Tensor:
    """DenseDepth's edge term: ``mean |∂x ŷ - ∂x y| + mean |∂y ŷ - ∂y y|`` (seed 003 eq. 3);
    with ``mask``, only differences between two valid pixels count."""
    dx = (pred[..., :, 1:] - pred[..., :, :-1]) - (target[..., :, 1:] - target[..., :, :-1])
    dy = (pred[..., 1:, :] - pred[..., :-1, :]) - (target[..., 1:, :] - target[..., :-1, :])
    mx = my = None
    if mask is not None:
        mx = mask[..., :, 1:] & mask[..., :, :-1]
        my = mask[..., 1:, :] & mask[..., :-1, :]
    return _masked_mean(dx.abs(), mx) + _masked_mean(dy.abs(), my)
