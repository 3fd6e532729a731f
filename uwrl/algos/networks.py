"""Q-networks, sized from the observation and action specs. ``algo.network`` picks one by name."""
from __future__ import annotations

import math

import torch
from torch import nn

from uwrl.registry import NETWORKS


class NatureCNN(nn.Module):
    """Mnih et al. 2015 torso (the seed's table): conv 8x8/4 x32, 4x4/2 x64, 3x3/1 x64."""

    def __init__(self, in_shape: tuple[int, ...]):
        super().__init__()
        c = in_shape[0]
        self.net = nn.Sequential(
            nn.Conv2d(c, 32, 8, 4), nn.ReLU(), nn.Conv2d(32, 64, 4, 2), nn.ReLU(),
            nn.Conv2d(64, 64, 3, 1), nn.ReLU(), nn.Flatten())
        with torch.no_grad():
            self.out_dim = int(self.net(torch.zeros(1, *in_shape)).shape[1])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class CtrlNet(nn.Module):
    """Seed 000's CtrlNet ConvNet: a four-layer fully-convolutional feature extractor on the depth
    map (no pooling, no fully-connected layer; the dueling heads of :class:`QNetwork` follow).
    conv 8x8/4 x32, 4x4/2 x64, 3x3/2 x64, 3x3/1 x64: the Nature torso with a fourth, strided
    layer, which a 416x128 map needs (it leaves 64 x 4 x 22 features instead of 64 x 12 x 48)."""

    def __init__(self, in_shape: tuple[int, ...]):
        super().__init__()
        c = in_shape[0]
        self.net = nn.Sequential(
            nn.Conv2d(c, 32, 8, 4), nn.ReLU(), nn.Conv2d(32, 64, 4, 2), nn.ReLU(),
            nn.Conv2d(64, 64, 3, 2), nn.ReLU(), nn.Conv2d(64, 64, 3, 1), nn.ReLU(), nn.Flatten())
        with torch.no_grad():
            self.out_dim = int(self.net(torch.zeros(1, *in_shape)).shape[1])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class MLPTorso(nn.Module):
    def __init__(self, in_shape: tuple[int, ...], hidden: int = 256):
        super().__init__()
        self.net = nn.Sequential(nn.Flatten(), nn.Linear(math.prod(in_shape), hidden), nn.ReLU(),
                                 nn.Linear(hidden, hidden), nn.ReLU())
        self.out_dim = hidden

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class ArmCNN(nn.Module):
    """A small CNN for the arm scene's few flat shapes at the native 84x84: stride-2 convolutions
    (conv 4x4/2 x16, 3x3/2 x32, 3x3/2 x64, 3x3/1 x64) over the frames plus two coordinate
    channels (CoordConv, Liu et al. 2018), so positions, which the actions depend on to a
    fraction of a pixel, need not be inferred from padding. 7.2 M multiply-adds per 84x84
    frame against the Nature torso's 9.3 M."""

    layers = ((16, 4, 2), (32, 3, 2), (64, 3, 2), (64, 3, 1))    # (channels, kernel, stride)

    def __init__(self, in_shape: tuple[int, ...]):
        super().__init__()
        c, h, w = in_shape
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, h), torch.linspace(-1, 1, w), indexing="ij")
        self.register_buffer("coords", torch.stack([xs, ys])[None], persistent=False)
        mods, c_in = [], c + 2
        for c_out, k, s in self.layers:
            mods += [nn.Conv2d(c_in, c_out, k, s), nn.ReLU()]
            c_in = c_out
        self.net = nn.Sequential(*mods, nn.Flatten())
        with torch.no_grad():
            self.out_dim = int(self.forward(torch.zeros(1, *in_shape)).shape[1])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        coords = self.coords.expand(x.shape[0], -1, -1, -1).to(x.dtype)
        return self.net(torch.cat([x, coords], 1))


class ArmCNNStride4(ArmCNN):
    """:class:`ArmCNN` with a Nature-style stride-4 first layer and fewer channels (conv 8x8/4 x16,
    4x4/2 x32, 3x3/1 x32, still CoordConv at 84x84): about 4x faster per update on one CPU thread,
    which is what a few-minute distillation (the quickstart) spends its time on."""

    layers = ((16, 8, 4), (32, 4, 2), (32, 3, 1))


class ObstacleCNN(nn.Module):
    """A small CNN for the obstacle field's 416x128 camera: a 2x2 average pool (208x64 over the
    80 deg field of view: a 0.4 m pillar, the scene's thinnest, at 5 m still spans ~12 columns),
    then conv 5x5/2 x16, 3x3/2 x32, 3x3/2 x64, 3x3/2 x64 (padding keeps a 13x4 grid of the image's
    layout: where an obstacle is, left or right, is what the steering depends on). 13 M multiply-adds per frame against CtrlNet's 40 M: a batch-64
    update on one CPU thread took 0.6 s against CtrlNet's 1.9 s (measured), and updates are what a
    distillation of <= 30 min spends its time on."""

    layers = ((16, 5, 2, 2), (32, 3, 2, 1), (64, 3, 2, 1), (64, 3, 2, 1))    # (channels, kernel, stride, pad)
    pool = 2

    def __init__(self, in_shape: tuple[int, ...]):
        super().__init__()
        mods, c_in = [nn.AvgPool2d(self.pool)] if self.pool > 1 else [], in_shape[0]
        for c_out, k, s, p in self.layers:
            mods += [nn.Conv2d(c_in, c_out, k, s, p), nn.ReLU()]
            c_in = c_out
        self.net = nn.Sequential(*mods, nn.Flatten())
        with torch.no_grad():
            self.out_dim = int(self.forward(torch.zeros(1, *in_shape)).shape[1])

    def prepare(self, x: torch.Tensor) -> torch.Tensor:
        return x

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(self.prepare(x))


class ObstacleCNNInverseDepth(ObstacleCNN):
    """:class:`ObstacleCNN` on inverse depth ``k / (d + k)`` of the depth map ``d`` in units of the
    far plane (as :class:`QNetwork` scales it), ``k`` = 1 m at the obstacle camera's 30 m far plane
    (uwrl.sim.camera.CameraConfig.far): 0.5, 1, 2, 5, 30 m -> 0.67, 0.5, 0.33, 0.17, 0.03, where
    d / far puts the 0.5-5 m that steering depends on into 0.017-0.17 and open water at 1."""

    knee = 1.0 / 30.0

    def prepare(self, x: torch.Tensor) -> torch.Tensor:
        return self.knee / (x.clamp_min(0.0) + self.knee)


class QuadDepthCNN(ObstacleCNNInverseDepth):
    """The inverse-depth CNN for the quadrotor obstacle task's 64x48 depth (far plane 20 m, so the
    knee of 1 m is 1/20): no pooling (a 0.3 m trunk at 5 m spans ~2 columns), conv 5x5/2 x16, 3x3/2
    x32, 3x3/2 x64 -> 64 x 6 x 8 features, where left, centre and right stay apart."""

    layers = ((16, 5, 2, 2), (32, 3, 2, 1), (64, 3, 2, 1))
    pool = 1
    knee = 1.0 / 20.0


NETWORKS.register("obstacle_cnn")(ObstacleCNN)
NETWORKS.register("quad_depth_cnn")(QuadDepthCNN)
NETWORKS.register("obstacle_cnn_invdepth")(ObstacleCNNInverseDepth)
NETWORKS.register("nature_cnn")(NatureCNN)
NETWORKS.register("arm_cnn_s4")(ArmCNNStride4)
NETWORKS.register("arm_cnn")(ArmCNN)
NETWORKS.register("mlp")(MLPTorso)
NETWORKS.register("ctrlnet")(CtrlNet)


class QNetwork(nn.Module):
    """Torso + head over ``n_actions``. Dueling: ``Q = V + A - mean(A)`` (Wang et al. 2016).
    uint8 images are scaled to [0, 1] here, so buffers keep the compact uint8 frames; float
    observations are multiplied by ``obs_scale`` (1 / the spec's upper bound, e.g. 1 / far for depth)."""

    def __init__(self, torso: nn.Module, n_actions: int, hidden: int = 512, dueling: bool = False,
                 bf16: bool = False, channels_last: bool = False, obs_scale: float = 1.0):
        super().__init__()
        self.torso, self.dueling, self.bf16, self.channels_last = torso, dueling, bf16, channels_last
        self.obs_scale = float(obs_scale)
        d = torso.out_dim
        if dueling:
            self.value = nn.Sequential(nn.Linear(d, hidden), nn.ReLU(), nn.Linear(hidden, 1))
            self.adv = nn.Sequential(nn.Linear(d, hidden), nn.ReLU(), nn.Linear(hidden, n_actions))
        else:
            self.head = nn.Sequential(nn.Linear(d, hidden), nn.ReLU(), nn.Linear(hidden, n_actions))
        if channels_last:
            self.to(memory_format=torch.channels_last)

    def forward(self, obs: torch.Tensor, with_features: bool = False):
        """Q (or logits); ``with_features``: also the torso's output (an auxiliary head's input)."""
        x = obs.float() / 255.0 if obs.dtype == torch.uint8 else obs.float() * self.obs_scale
        if self.channels_last and x.dim() == 4:
            x = x.contiguous(memory_format=torch.channels_last)
        with torch.autocast(x.device.type, dtype=torch.bfloat16, enabled=self.bf16):
            f = self.torso(x)             # the convolutions are where bf16 pays
        f = f.float()                     # heads in fp32: bf16 would quantise Q (0.125 apart near 20)
        if self.dueling:
            a = self.adv(f)
            out = self.value(f) + a - a.mean(-1, keepdim=True)
        else:
            out = self.head(f)
        return (out, f) if with_features else out


def build_q_network(name: str, obs_shape: tuple[int, ...], n_actions: int, dueling: bool,
                    bf16: bool = False, channels_last: bool = False, obs_scale: float = 1.0,
                    hidden: int = 512) -> QNetwork:
    torso = NETWORKS.get(name)(tuple(obs_shape))
    return QNetwork(torso, n_actions, hidden=hidden, dueling=dueling, bf16=bf16, channels_last=channels_last,
                    obs_scale=obs_scale)


def gradient_step(loss, optim, params, max_grad_norm: float, what: str, hint: str) -> float:
    """One optimiser step on ``loss`` with gradient-norm clipping; a non-finite loss is a one-line
    error (``what`` names the update, ``hint`` the fix). Returns the pre-clip gradient norm."""
    if not torch.isfinite(loss):
        raise FloatingPointError(f"{what}: loss became {loss.item()} ({hint})")
    optim.zero_grad(set_to_none=True)
    loss.backward()
    grad = torch.nn.utils.clip_grad_norm_(params, max_grad_norm, foreach=True)
    optim.step()
    return float(grad)
