"""Image augmentation for learners (the task's frames are untouched). DrQ's random shift (Kostrikov et al. 2020, §3.1;
Yarats et al. 2021, DrQ-v2 §3): pad each image by ``pad`` pixels replicating its border, crop a
random window of the original size back; one shift per sample, the same for all of its stacked
frames. Done as one gather of clamped row and column indices, so uint8 frames stay uint8.
Gaussian noise on uint8 frames: the sensor noise of the seed's agents B and C (20 grey levels)."""
from __future__ import annotations

import torch

__all__ = ["random_shift", "add_noise"]


def random_shift(x: torch.Tensor, pad: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """``x`` [B, C, H, W] shifted by an integer in [-pad, pad] per sample along each image axis;
    pixels shifted in from outside repeat the border row or column (replicate padding)."""
    if x.dim() != 4:
        raise ValueError(f"random_shift takes [batch, channels, height, width] images (got shape {tuple(x.shape)})")
    if pad <= 0:
        return x
    b, _, h, w = x.shape
    dy, dx = (torch.randint(0, 2 * pad + 1, (2, b), generator=generator) - pad).to(x.device)
    rows = (torch.arange(h, device=x.device)[None] + dy[:, None]).clamp_(0, h - 1)     # [B, H]
    cols = (torch.arange(w, device=x.device)[None] + dx[:, None]).clamp_(0, w - 1)     # [B, W]
    rows = rows[:, None, :, None].expand(b, x.shape[1], h, w)
    out = torch.gather(x, 2, rows)
    cols = cols[:, None, None, :].expand(b, x.shape[1], h, w)
    return torch.gather(out, 3, cols)


def add_noise(x: torch.Tensor, std: float, generator: torch.Generator | None = None) -> torch.Tensor:
    """uint8 images ``x`` plus Gaussian noise of ``std`` grey levels, rounded and clipped to [0, 255]."""
    if x.dtype != torch.uint8:
        raise ValueError(f"add_noise takes uint8 images (got {x.dtype})")
    noise = torch.randn(x.shape, generator=generator) * std
    return (x.float() + noise).round_().clamp_(0, 255).to(torch.uint8)
