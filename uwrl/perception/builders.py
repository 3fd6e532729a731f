"""``perception=<name>`` builders: each loads its trained model from ``cfg.checkpoint``.

A missing checkpoint (unset, or no such file) is a one-line ``CheckpointError`` naming the
experiment that makes one; untrained weights are never used. The builder returns a
:class:`PerceptionModel`, which takes camera images and gives the model's map in its units.
"""
from __future__ import annotations

from typing import Any, Optional

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from uwrl.perception.checkpoint import load_checkpoint, model_from_checkpoint
from uwrl.perception.models.base import PerceptionNet
from uwrl.registry import PERCEPTION

__all__ = ["PerceptionModel", "build_perception", "load_perception", "to_rgb01"]


def to_rgb01(images: Tensor) -> Tensor:
    """uint8 (B, H, W, 3) or (B, 3, H, W), or float in [0, 1] → float (B, 3, H, W) in [0, 1]."""
    x = torch.as_tensor(images)
    if x.dim() == 3:
        x = x.unsqueeze(0)
    if x.shape[-1] == 3 and x.shape[1] != 3:
        x = x.permute(0, 3, 1, 2)
    if x.dtype == torch.uint8:
        return x.float() / 255.0
    return x.float()


class PerceptionModel(nn.Module):
    """A trained perception network and what its checkpoint says about it.

    ``forward(images)`` → (B, 1, h, w): metric depth in m (a monocular model's depth times its
    fixed ``scale_factor``) or transmission in [0, 1]. Images of another size than the model was
    trained at are resized to that size first (bilinear) and the map comes back at it.
    """

    def __init__(self, net: PerceptionNet, checkpoint: dict[str, Any]):
        super().__init__()
        self.net = net.eval()
        self.name = checkpoint["model"]
        self.output_kind = checkpoint["output"]["kind"]
        self.output_units = checkpoint["output"]["units"]
        self.monocular = bool(checkpoint.get("monocular"))
        self.scale_factor = float(checkpoint["scale_factor"]) if self.monocular else 1.0
        self.camera = dict(checkpoint.get("camera") or {})
        inp = checkpoint["input"]
        self.input_hw = (inp["height"], inp["width"]) if inp.get("height") else None
        self.checkpoint_path = checkpoint.get("path")
        self.source = dict(checkpoint.get("source") or {})   # experiment, simulator, camera it was trained on

    @torch.no_grad()
    def forward(self, images: Tensor) -> Tensor:
        x = to_rgb01(images).to(next(self.net.parameters()).device)
        if self.input_hw is not None and tuple(x.shape[-2:]) != self.input_hw:
            x = F.interpolate(x, size=self.input_hw, mode="bilinear", align_corners=False)
        out = self.net.predict(x, **self.camera)
        return out * self.scale_factor if self.monocular else out

    def extra_repr(self) -> str:
        return (f"name={self.name}, output={self.output_kind} [{self.output_units}], input={self.input_hw}, "
                f"scale_factor={self.scale_factor}, checkpoint={self.checkpoint_path}")


def load_perception(name: str, checkpoint: Optional[str]) -> PerceptionModel:
    ck = load_checkpoint(checkpoint, expect=name)
    return PerceptionModel(model_from_checkpoint(ck), ck)


def build_perception(cfg: Any) -> Optional[PerceptionModel]:
    """``perception=<name>``: a declared network is loaded from ``perception.checkpoint`` (never
    untrained); any other entry is called (``none``: None, raw observations)."""
    builder = PERCEPTION.get(cfg["name"] if isinstance(cfg, dict) else cfg.name)
    if isinstance(builder, type) and issubclass(builder, PerceptionNet):
        if builder.output_kind not in ("depth", "transmission"):
            raise ValueError(f"perception={builder.name} predicts a {builder.output_kind}, not a map for the observation "
                             f"path (fix: algo={builder.name} with its checkpoint, and perception=none or a depth model)")
        ckpt = cfg.get("checkpoint") if isinstance(cfg, dict) else getattr(cfg, "checkpoint", None)
        return load_perception(builder.name, ckpt)
    return builder(cfg)
