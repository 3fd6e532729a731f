"""Perception in the observation path: a frozen model from its checkpoint runs on the camera
images of every step, batched, and its map joins the observation.

One :class:`PerceptionObserver` does the work; its env faces (``uwrl.envs.perceived``: a core
that training, evaluation and the bench step, and a Gymnasium wrapper) only say where it runs, so
training, evaluation and a Gymnasium user see the same map.

The model reads ``in_key`` (uint8 RGB (B, 3, H, W)) and writes ``out_key`` (float32 (B, 1, h, w):
metric depth in m — a monocular model's depth times the fixed scale factor of its checkpoint —
or transmission in [0, 1]). When ``out_key`` already holds the simulator's ground truth (an
observation ``both`` has ``depth``), that moves to ``<out_key>_gt``: the policy reads the
prediction under the key it would read the ground truth from, never the ground truth; the
recording keeps both for side-by-side replay.
"""
from __future__ import annotations

import copy
from contextlib import nullcontext

import torch

from uwrl.perception.builders import PerceptionModel
from uwrl.checks import require
from dataclasses import dataclass, field
from typing import Optional


def pool_factors(map_hw: tuple[int, int], obs_hw: tuple[int, int], key: str) -> tuple[int, int]:
    """The integer (rows, columns) factors that pool a model's map to the observation's ``key`` size."""
    (H, W), (h, w) = map_hw, obs_hw
    if H % h or W % w:
        raise ValueError(f"perception: the model's {W}x{H} map does not pool to the observation's {w}x{h} "
                         f"'{key}' (fix: a camera or task image size that divides)")
    return H // h, W // w


@dataclass
class ObserveConfig:
    """How a perception model runs in the observation path (uwrl.perception.observe)."""
    in_key: str = "rgb"                   # the camera images it reads
    out_key: Optional[str] = None         # where its map goes; null = by output: depth | transmission
    batch: int = 8                        # images per forward pass
    bf16: bool = False                    # bfloat16 CPU autocast
    channels_last: bool = False

    def __post_init__(self) -> None:
        require(self.batch >= 1, f"perception.observe.batch must be >= 1 (got {self.batch})")


@dataclass
class PerceptionInLoop:
    """What every ``perception=<name>`` config node has beside the model's own settings."""
    checkpoint: Optional[str] = None      # a trained model (uwrl.perception.checkpoint); required in the loop
    observe: ObserveConfig = field(default_factory=ObserveConfig)


__all__ = ["PerceptionObserver", "gt_key"]


def gt_key(out_key: str) -> str:
    return f"{out_key}_gt"


class PerceptionObserver:
    """``observer(obs)`` for a dict of (B, ...) arrays or tensors → the same dict with ``out_key``
    set to the model's map (and a ground truth found there moved to ``<out_key>_gt``).
    ``batch_size`` images per forward pass; ``bf16`` CPU autocast, ``channels_last`` memory
    format (the bench's fastest variant). Depth is clipped to [0, ``max_depth``] m (the camera's
    far plane: what the simulator's depth could say), transmission lies in [0, 1]."""

    def __init__(self, model: PerceptionModel, in_key: str = "rgb", out_key: str | None = None,
                 batch_size: int = 8, bf16: bool = False, channels_last: bool = False, max_depth: float = 30.0):
        self.model = model.eval()
        for p in self.model.parameters():
            p.requires_grad_(False)
        if channels_last:
            self.model = copy.deepcopy(self.model).to(memory_format=torch.channels_last)
        self.in_key = in_key
        self.out_key = out_key or model.output_kind
        self.batch_size, self.bf16 = max(1, int(batch_size)), bool(bf16)
        self.high = 1.0 if model.output_kind == "transmission" else float(max_depth)

    @torch.no_grad()
    def predict(self, images) -> torch.Tensor:
        """uint8 (B, 3, H, W) → float32 (B, 1, h, w)."""
        x = torch.as_tensor(images)
        outs = []
        for i in range(0, x.shape[0], self.batch_size):
            xb = x[i:i + self.batch_size]   # the input stays contiguous: a channels-last uint8 input made
                                            # GeoNet's step ~20 % slower (measured: 33 against 27 ms)
            with torch.autocast("cpu", dtype=torch.bfloat16) if self.bf16 else nullcontext():
                outs.append(self.model(xb).float())
        return torch.cat(outs).clamp_(0.0, self.high).contiguous()

    def out_shape(self, image_shape: tuple[int, int, int]) -> tuple[int, int, int]:
        """The map's (1, h, w) for camera images of (3, H, W)."""
        return tuple(self.predict(torch.zeros(1, *image_shape, dtype=torch.uint8)).shape[1:])

    def __call__(self, obs: dict) -> dict:
        if self.in_key not in obs:
            raise ValueError(f"perception reads observation key '{self.in_key}', the env gives {sorted(obs)} "
                           f"(fix: task.observation=both or rgb, or perception.in_key=<one of them>)")
        out = dict(obs)
        pred = self.predict(obs[self.in_key])
        if self.out_key in obs:
            out[gt_key(self.out_key)] = obs[self.out_key]
            h, w = obs[self.out_key].shape[-2:]
            H, W = pred.shape[-2:]
            if (h, w) != (H, W):                        # min-pooled, so a thin obstacle keeps its nearest depth
                pred = -torch.nn.functional.max_pool2d(-pred, pool_factors((H, W), (h, w), self.out_key))
        out[self.out_key] = pred if isinstance(obs[self.in_key], torch.Tensor) else pred.numpy()
        return out
