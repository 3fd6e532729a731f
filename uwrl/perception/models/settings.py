"""Hyper-parameters of the perception models (plain dataclasses, no torch).

``uwrl.config`` extends each with ``name`` and ``checkpoint`` to make the ``perception=<name>``
schema; a checkpoint stores the settings its weights were trained with (``dataclasses.asdict``),
and the model is rebuilt from those, not from the run's config.

Training defaults are the seeds' where they give one (DESIGN.md §4):
* GeoNet (seed 000): ResNet18 hourglass, 3 scales, loss per scale j
  ``0.8·min_s L1 + 0.1·SSIM term + 0.1/2^j·smoothness``, Adam 1e-4, 416×128.
* MonoDepth baseline (Godard et al. 2017): α = 0.85 SSIM / 0.15 L1 appearance, smoothness 0.1/2^s,
  left-right consistency 1.0, 4 scales, disparity ≤ 0.3·width, with GeoNet's optimiser and size.
* Supervised depth (seed 003): ``0.1·L1 + gradient + DSSIM``, Adam 1e-4, batch 4, from scratch.
* Transmission CNN (seed 001): 16×16 patches, L2, Adam (its default 1e-3), batch 5.
"""
from __future__ import annotations

from dataclasses import dataclass, field


def _check(cond: bool, msg: str) -> None:
    if not cond:
        raise ValueError(msg)


@dataclass
class _ImageSettings:
    height: int = 128                   # px, the seeds' 416×128 input
    width: int = 416
    norm_mean: float = 0.45             # the network sees (rgb01 - mean) / std (Monodepth2's values)
    norm_std: float = 0.225
    lr: float = 1e-4                    # Adam
    batch_size: int = 4

    def _check_image(self) -> None:
        _check(self.height >= 32 and self.width >= 32,
               f"perception: height and width must be >= 32 px (got {self.width}x{self.height})")
        _check(self.norm_std > 0 and self.lr > 0 and self.batch_size > 0,
               "perception: norm_std, lr and batch_size must be > 0")


@dataclass
class GeoNetSettings(_ImageSettings):
    min_depth: float = 0.1              # m; sigmoid disparity maps to depth in [min_depth, max_depth]
    max_depth: float = 30.0             # m (the sim camera's far plane)
    num_scales: int = 3                 # output scales 0..num_scales-1 (1, 1/2, 1/4)
    rotation: str = "euler"             # euler (SfMLearner/GeoNet) | axisangle (Monodepth2)
    pose_scale: float = 0.01            # PoseNet output scaling (SfMLearner/GeoNet)
    num_sources: int = 2                # source frames the PoseNet sees beside the target (a triplet: 2)
    pose_source: str = "posenet"        # posenet (the seed) | odometry: the vehicle's navigation poses
                                        # (what DVL + IMU give a real AUV) replace the PoseNet; depth in metres
    l1_weight: float = 0.8              # alpha_1 (seed 000)
    ssim_weight: float = 0.1            # alpha_2, on the (1 - SSIM)/2 term
    smooth_weight: float = 0.1          # alpha_3, divided by 2^j at scale j
    padding: str = "border"             # grid_sample padding of the warp: border | zeros
    upsample_to_full: bool = True       # photometric loss at full resolution (Monodepth2), else per scale
    mask_out_of_view: bool = False      # drop pixels no source sees (off: can be gamed by leaving the view)
    normalize_depth: bool = False       # warp with depth / its per-image mean (Wang et al. CVPR 2018): the
                                        # loss cannot shrink the depth's scale (the inference output is unchanged)

    def __post_init__(self) -> None:
        self._check_image()
        _check(0 < self.min_depth < self.max_depth, "perception: need 0 < min_depth < max_depth")
        _check(1 <= self.num_scales <= 4, f"perception.num_scales must be in 1..4 (got {self.num_scales})")
        _check(self.num_sources >= 1, f"perception.num_sources must be >= 1 (got {self.num_sources})")
        _check(self.pose_source in ("posenet", "odometry"),
               f"perception.pose_source must be posenet or odometry (got {self.pose_source!r})")
        _check(not (self.pose_source == "odometry" and self.normalize_depth),
               "perception: odometry poses are metric, the depth must not be normalised "
               "(fix: perception.normalize_depth=false)")
        _check(self.rotation in ("euler", "axisangle"),
               f"perception.rotation must be euler or axisangle (got {self.rotation})")
        _check(self.padding in ("border", "zeros"), f"perception.padding must be border or zeros (got {self.padding})")
        _check(min(self.l1_weight, self.ssim_weight, self.smooth_weight) >= 0 and self.pose_scale > 0,
               "perception: loss weights must be >= 0 and pose_scale > 0")


@dataclass
class MonodepthSettings(_ImageSettings):
    max_disp: float = 0.3               # disparity = max_disp·sigmoid, a fraction of the image width
    num_scales: int = 4
    alpha: float = 0.85                 # appearance: alpha·(1 - SSIM)/2 + (1 - alpha)·L1
    smooth_weight: float = 0.1          # divided by 2^s at scale s
    lr_weight: float = 1.0              # left-right disparity consistency
    min_depth: float = 0.1              # m, clamp of f·B/disparity at inference
    max_depth: float = 30.0

    def __post_init__(self) -> None:
        self._check_image()
        _check(0 < self.max_disp <= 1, f"perception.max_disp must be in (0, 1] (got {self.max_disp})")
        _check(1 <= self.num_scales <= 4, f"perception.num_scales must be in 1..4 (got {self.num_scales})")
        _check(0 <= self.alpha <= 1, f"perception.alpha must be in [0, 1] (got {self.alpha})")
        _check(self.smooth_weight >= 0 and self.lr_weight >= 0, "perception: loss weights must be >= 0")
        _check(0 < self.min_depth < self.max_depth, "perception: need 0 < min_depth < max_depth")


@dataclass
class SupervisedDepthSettings(_ImageSettings):
    min_depth: float = 0.1              # m
    max_depth: float = 30.0             # m; the net regresses depth / max_depth ("depth") or
    target: str = "depth"               # min_depth / depth ("inverse", DenseDepth's DepthNorm)
    decoder_width: float = 0.5          # decoder's first width = decoder_width · 512 (DenseDepth: 0.5)
    l1_weight: float = 0.1              # seed 003: 0.1·L1 + gradient + DSSIM
    grad_weight: float = 1.0
    ssim_weight: float = 1.0            # on the seed's 1 - SSIM (its eq. 4)

    def __post_init__(self) -> None:
        self._check_image()
        _check(0 < self.min_depth < self.max_depth, "perception: need 0 < min_depth < max_depth")
        _check(self.target in ("depth", "inverse"), f"perception.target must be depth or inverse (got {self.target})")
        _check(0 < self.decoder_width <= 2, f"perception.decoder_width must be in (0, 2] (got {self.decoder_width})")
        _check(min(self.l1_weight, self.grad_weight, self.ssim_weight) >= 0, "perception: loss weights must be >= 0")


@dataclass
class TransmissionCNNSettings:
    lr: float = 1e-3                    # Adam (the seed names Adam, not its rate: Adam's default)
    batch_size: int = 5                 # patches per batch (the seed's five)
    t_low: float = 0.0                  # synthetic t ~ U(t_low, t_high) per patch (the seed: 0..1)
    t_high: float = 1.0
    # direction of escape (seed 001 §C.1): the vehicle's silhouette as a fraction of the image
    escape_window: list[float] = field(default_factory=lambda: [0.3, 0.3])   # [height, width] fractions
    escape_max_transmission: float = 0.5  # a window is free only if its mean t <= this (else: pitch up)

    def __post_init__(self) -> None:
        _check(self.lr > 0 and self.batch_size > 0, "perception: lr and batch_size must be > 0")
        _check(0 <= self.t_low < self.t_high <= 1, "perception: need 0 <= t_low < t_high <= 1")
        _check(len(self.escape_window) == 2 and all(0 < f <= 1 for f in self.escape_window),
               f"perception.escape_window must be [height, width] fractions in (0, 1] (got {list(self.escape_window)})")
        _check(0 < self.escape_max_transmission <= 1, "perception.escape_max_transmission must be in (0, 1]")
