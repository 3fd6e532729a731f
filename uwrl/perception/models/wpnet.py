"""WPNet of seed 003: the waypoint regressor that flies the quadrotor from an RGB-D image.

Two parallel branches on the same input (the seed's single network failed on the different scales
of the position and the quaternion [S L87]), each per Table 1 [S L96-111]:
``conv3x3 16 + ReLU + maxpool 2 -> conv3x3 32 + ReLU + maxpool 2 -> conv3x3 64 + ReLU + maxpool 2
-> flatten -> Linear 500 -> Dropout 0.2 -> Linear 100 -> Dropout 0.2 -> Linear 20 -> head``, the
head ``-> 3`` (waypoint forward, right, down in m, yaw frame) in one branch and ``-> 4`` (quaternion
x, y, z, w of the relative yaw, normalised to unit length) in the other. The convolutions are
unpadded: Table 1's 73600 = 64 x 25 x 46 is what a 384x216 input leaves; the flatten size follows
the training image (128x96: 64 x 10 x 14). ReLU after the hidden linears is our choice (Table 1
names none there).

Input (``input``): ``depth`` (1 channel, the seed's first conv), ``rgbd`` (RGB + depth, 4) or
``rgbd_fs`` (RGB-D of ``frames`` frames ``frame_gap`` dataset frames apart, oldest first, 4 x frames:
the seed's Fig. 3). RGB in [0, 1], depth / ``max_depth`` (nothing hit = the far plane = 1).

Loss (Eq. 5, a sum over the waypoint's parts [S L94, 113-115]): ``MSE(xyz) + MSE(quaternion)``,
each the mean over the batch and components. Optimiser defaults are the seed's: Adam 1e-3, weight
decay 1e-6, batch 16, 30 epochs [S L122].
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.utils.data import Dataset

from .base import PerceptionNet, perception_model
from .settings import _check

__all__ = ["WPNetSettings", "WPNet", "FrameStack", "conv_output_hw", "waypoint_errors", "STRAIGHT_AHEAD"]

INPUTS = {"depth": 1, "rgbd": 4}          # channels per frame of each input kind (rgbd_fs: rgbd per frame)

#: the straight-ahead waypoint (1.5 m forward, identity quaternion): the baseline label a trained net must beat
STRAIGHT_AHEAD = (1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


@dataclass
class WPNetSettings:
    input: str = "rgbd"                 # depth | rgbd | rgbd_fs (RGB-D x frames, the seed's Fig. 3)
    frames: int = 3                     # rgbd_fs: frames stacked on the channels (issue 16 §5)
    frame_gap: int = 2                  # rgbd_fs: dataset frames between stacked frames (8 Hz dataset, 4 Hz
                                        # policy: 0.25 s apart in both)
    height: int = 96                    # px, the quadrotor camera (the trainer sets the dataset's)
    width: int = 128
    max_depth: float = 20.0             # m, depth is fed as depth / max_depth (the camera's far plane, issue 16 §1)
    dropout: float = 0.2                # Table 1
    lr: float = 1e-3                    # Adam [S L122]
    weight_decay: float = 1e-6          # [S L122]
    batch_size: int = 16                # [S L122]
    depth_source: str = "gt"            # the training frames' depth: gt (the simulator's, the seed's modular
                                        # training) | predicted (depth_checkpoint's prediction, as in the loop)
    depth_checkpoint: Optional[str] = None   # depth_source=predicted: a depth model.pt | latest:<exp>

    def __post_init__(self) -> None:
        _check(self.input in ("depth", "rgbd", "rgbd_fs"),
               f"perception.input must be depth, rgbd or rgbd_fs (got {self.input!r})")
        _check(self.frames >= 1 and self.frame_gap >= 1,
               f"perception.frames and frame_gap must be >= 1 (got {self.frames}, {self.frame_gap})")
        _check(0 <= self.dropout < 1, f"perception.dropout must be in [0, 1) (got {self.dropout})")
        _check(self.max_depth > 0 and self.lr > 0 and self.batch_size > 0 and self.weight_decay >= 0,
               "perception: max_depth, lr and batch_size must be > 0, weight_decay >= 0")
        _check(self.depth_source in ("gt", "predicted"),
               f"perception.depth_source must be gt or predicted (got {self.depth_source!r})")
        _check(self.depth_source == "gt" or bool(self.depth_checkpoint),
               "perception.depth_source=predicted needs the depth model (fix: perception.depth_checkpoint=latest:quad_depth)")
        h, w = conv_output_hw(self.height, self.width)
        _check(h >= 1 and w >= 1, f"perception: WPNet's three unpadded conv + pool stages need images of at least "
                                  f"22x22 px (got {self.width}x{self.height})")

    @property
    def stacked(self) -> int:
        """Frames per sample (1 unless rgbd_fs)."""
        return self.frames if self.input == "rgbd_fs" else 1

    @property
    def channels(self) -> int:
        return INPUTS["depth" if self.input == "depth" else "rgbd"] * self.stacked


def conv_output_hw(height: int, width: int) -> tuple[int, int]:
    """(h, w) after Table 1's three ``conv3x3 (no padding) + maxpool 2`` stages."""
    for _ in range(3):
        height, width = (height - 2) // 2, (width - 2) // 2
    return height, width


def _branch(cin: int, height: int, width: int, out: int, dropout: float) -> nn.Sequential:
    h, w = conv_output_hw(height, width)
    return nn.Sequential(
        nn.Conv2d(cin, 16, 3), nn.ReLU(inplace=True), nn.MaxPool2d(2),
        nn.Conv2d(16, 32, 3), nn.ReLU(inplace=True), nn.MaxPool2d(2),
        nn.Conv2d(32, 64, 3), nn.ReLU(inplace=True), nn.MaxPool2d(2),
        nn.Flatten(),
        nn.Linear(64 * h * w, 500), nn.ReLU(inplace=True), nn.Dropout(dropout),
        nn.Linear(500, 100), nn.ReLU(inplace=True), nn.Dropout(dropout),
        nn.Linear(100, 20), nn.ReLU(inplace=True),
        nn.Linear(20, out))


def quaternion_yaw(q: Tensor) -> Tensor:
    """Yaw (rad) of quaternions (..., 4) x, y, z, w about the down axis."""
    x, y, z, w = q.unbind(-1)
    return torch.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def waypoint_errors(pred: Tensor, label: Tensor) -> dict[str, Tensor]:
    """Per-sample squared errors of (B, 7) waypoints: ``xyz`` (m^2, summed over the 3 axes),
    ``quat`` (summed over 4), ``yaw`` (rad, absolute, wrapped)."""
    d = pred[:, 3:] - label[:, 3:]
    dyaw = torch.remainder(quaternion_yaw(pred[:, 3:]) - quaternion_yaw(label[:, 3:]) + math.pi, 2 * math.pi) - math.pi
    return {"xyz": ((pred[:, :3] - label[:, :3]) ** 2).sum(1), "quat": (d ** 2).sum(1), "yaw": dyaw.abs()}


@perception_model("wpnet", WPNetSettings)
class WPNet(PerceptionNet):
    """``forward(x)`` on (B, channels, H, W) -> (B, 7): xyz m + unit quaternion."""

    output_kind, output_units = "waypoint", "m"
    trained_by = "quad_wpnet_rgbd"
    title, supervision = "WPNet (seed 003)", "supervised, the map expert's waypoints"
    min_train_side = 22
    validation_metric = "loss"

    def __init__(self, settings: WPNetSettings | None = None):
        super().__init__(settings)
        s = self.settings
        self.xyz = _branch(s.channels, s.height, s.width, 3, s.dropout)
        self.quat = _branch(s.channels, s.height, s.width, 4, s.dropout)

    @classmethod
    def describe(cls, settings: dict) -> tuple[str, str, str]:
        kind = settings.get("input", "rgbd")
        return f"{cls.name}_{kind}", f"{cls.title}, {kind}", cls.supervision

    def input_normalisation(self) -> dict[str, Any]:
        s = self.settings
        return {"range": [0.0, 1.0], "mean": [0.0] * 3, "std": [1.0] * 3, "depth_scale_m": s.max_depth,
                "layout": f"B{s.channels}HW float32: per frame RGB in [0, 1] then depth / depth_scale_m, oldest first"}

    # ------------------------------------------------------------------ input
    def inputs_needed(self) -> tuple[str, ...]:
        """The observation keys the input is made of."""
        return ("depth",) if self.settings.input == "depth" else ("rgb", "depth")

    def assemble(self, rgb01: Tensor | None, depth: Tensor) -> Tensor:
        """The network input from ``rgb01`` (B, [k,] 3, H, W) in [0, 1] and ``depth`` (B, [k,] 1, H, W)
        in m (non-finite: nothing hit, the far plane), k = the stacked frames, oldest first."""
        s = self.settings
        if depth.dim() == 4:
            depth = depth[:, None]
        d = torch.nan_to_num(depth.float(), nan=s.max_depth, posinf=s.max_depth).clamp(0, s.max_depth) / s.max_depth
        if s.input == "depth":
            x = d
        else:
            if rgb01 is None:
                raise ValueError(f"perception=wpnet (input={s.input}) needs RGB beside the depth "
                                 f"(fix: an observation with rgb, or a model trained with input=depth)")
            if rgb01.dim() == 4:
                rgb01 = rgb01[:, None]
            x = torch.cat([rgb01.float(), d], 2)
        return x.flatten(1, 2)

    def check_input(self, x: Tensor) -> None:
        s = self.settings
        if x.dim() != 4 or x.shape[1] != s.channels:
            got = x.shape[1] if x.dim() == 4 else tuple(x.shape)
            raise ValueError(f"perception=wpnet (input={s.input}) takes {s.channels} channels, the observation gives "
                             f"{got} (fix: a WPNet trained on that input: perception.input=depth for 1 channel, rgbd "
                             f"for 4, rgbd_fs for 4 x frames)")
        if tuple(x.shape[-2:]) != (s.height, s.width):
            raise ValueError(f"perception=wpnet was trained on {s.width}x{s.height} images, the observation is "
                             f"{x.shape[-1]}x{x.shape[-2]} (fix: the training camera's size, or retrain on this camera)")

    def forward(self, x: Tensor) -> Tensor:
        self.check_input(x)
        q = self.quat(x)
        q = q / q.norm(dim=1, keepdim=True).clamp_min(1e-8)
        return torch.cat([self.xyz(x), q], 1)

    @torch.no_grad()
    def predict(self, x: Tensor, **_) -> Tensor:
        return self(x)

    # ------------------------------------------------------------------ training
    def sample_dataset(self, ds):
        """Frame stacks for ``rgbd_fs``, else the dataset's frames as they are."""
        s = self.settings
        return FrameStack(ds, s.frames, s.frame_gap) if s.input == "rgbd_fs" else ds

    def _input_of(self, batch: dict) -> Tensor:
        if self.settings.input == "rgbd_fs":
            return self.assemble(batch["rgb_stack"], torch.where(batch["hit_stack"], batch["depth_stack"],
                                                                 torch.full_like(batch["depth_stack"], math.inf)))
        depth = torch.where(batch["hit"], batch["depth"], torch.full_like(batch["depth"], math.inf))
        return self.assemble(batch.get("rgb"), depth)

    def loss_inputs(self, batch: dict, *, seed: int, trainer) -> dict:
        if "label" not in batch:
            raise ValueError("perception=wpnet learns the waypoint label of a quadrotor dataset's frames; this "
                             "dataset has none (fix: dataset=quad_forest or another quadrotor dataset)")
        return {"x": self._input_of(batch), "label": batch["label"]}

    def compute_loss(self, x: Tensor, label: Tensor, **_) -> tuple[Tensor, dict]:
        """Eq. 5: the position branch's MSE plus the quaternion branch's."""
        pred = self(x)
        mse_xyz = F.mse_loss(pred[:, :3], label[:, :3])
        mse_quat = F.mse_loss(pred[:, 3:], label[:, 3:])
        total = mse_xyz + mse_quat
        return total, {"loss": float(total.detach()), "mse_xyz": float(mse_xyz.detach()),
                       "mse_quat": float(mse_quat.detach())}

    def training_settings(self, trainer) -> dict[str, Any]:
        s = self.settings
        return {"input": s.input, "channels": s.channels, "weight_decay": s.weight_decay, "depth_source": s.depth_source,
                **({"frames": s.frames, "frame_gap": s.frame_gap} if s.input == "rgbd_fs" else {})}

    @torch.no_grad()
    def evaluate_batches(self, batches) -> dict[str, float]:
        """Waypoint metrics over collated batches: the loss and its two MSEs, position RMSE (m),
        mean absolute yaw error (deg), and the loss of the straight-ahead waypoint on the same labels."""
        was = self.training
        self.eval()
        sums = {"xyz": 0.0, "quat": 0.0, "yaw": 0.0, "straight_xyz": 0.0, "straight_quat": 0.0}
        n = 0
        for b in batches:
            label = b["label"].float()
            pred = self(self._input_of(b))
            e = waypoint_errors(pred, label)
            st = waypoint_errors(torch.tensor(STRAIGHT_AHEAD).expand_as(label), label)
            for k in ("xyz", "quat", "yaw"):
                sums[k] += float(e[k].sum())
            sums["straight_xyz"] += float(st["xyz"].sum())
            sums["straight_quat"] += float(st["quat"].sum())
            n += label.shape[0]
        self.train(was)
        n = max(n, 1)
        mse_xyz, mse_quat = sums["xyz"] / (3 * n), sums["quat"] / (4 * n)
        straight = sums["straight_xyz"] / (3 * n) + sums["straight_quat"] / (4 * n)
        return {"loss": mse_xyz + mse_quat, "mse_xyz": mse_xyz, "mse_quat": mse_quat,
                "position_rmse_m": math.sqrt(sums["xyz"] / n), "yaw_error_deg": math.degrees(sums["yaw"] / n),
                "straight_loss": straight, "loss_over_straight": (mse_xyz + mse_quat) / max(straight, 1e-12),
                "images": float(n)}


class FrameStack(Dataset):
    """Each sample of a frame dataset with the ``frames`` frames ending at it, ``gap`` frames apart
    in its sequence, oldest first (``rgb_stack`` (k, 3, H, W), ``depth_stack`` / ``hit_stack``
    (k, 1, H, W)); a frame before the sequence's start is the oldest one of the stack that exists,
    as a policy fills its stack with the first frame at an episode's start. Everything else is the
    newest frame's sample."""

    def __init__(self, ds, frames: int, gap: int):
        self.ds, self.frames, self.gap = ds, int(frames), int(gap)
        where = {(fid, fr["sequence"], fr["frame"]): i for i, (fid, fr) in enumerate(ds.items)}
        self.stacks = []
        for i, (fid, fr) in enumerate(ds.items):
            idx = [where.get((fid, fr["sequence"], fr["frame"] - k * self.gap)) for k in range(self.frames - 1, -1, -1)]
            oldest = next(j for j in idx if j is not None)          # the newest (this frame) always exists
            self.stacks.append([oldest if j is None else j for j in idx])

    def __len__(self) -> int:
        return len(self.ds)

    def __getattr__(self, name):
        if name == "ds":
            raise AttributeError(name)
        return getattr(self.ds, name)

    def __getitem__(self, i: int) -> dict:
        idx = self.stacks[i]
        samples = [self.ds[j] for j in idx]
        out = dict(samples[-1])
        out["rgb_stack"] = torch.stack([s["rgb"] for s in samples])
        out["depth_stack"] = torch.stack([s["depth"] for s in samples])
        out["hit_stack"] = torch.stack([s["hit"] for s in samples])
        return out
