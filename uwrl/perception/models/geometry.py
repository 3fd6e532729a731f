"""Camera geometry for view synthesis: pose vectors → 4×4 transforms, inverse warping with the
intrinsics (SfMLearner / GeoNet / Monodepth2), horizontal stereo warping (Monodepth).

Conventions (those of ``uwrl.sim.camera``): pixel centres at integer coordinates ``u = 0..W-1``,
``v = 0..H-1``; camera frame x right, y down, z forward; ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``.
A pose ``T`` (B, 4, 4) maps points of the *target* camera frame into the *source* camera frame,
so ``p_src ~ K·T·(D(p)·K⁻¹·p)`` and the target is reconstructed by sampling the source there.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = ["euler_to_matrix", "axis_angle_to_matrix", "pose_vec_to_mat", "pixel_grid", "project_target_pixels",
           "inverse_warp", "horizontal_warp", "scale_intrinsics"]


def euler_to_matrix(angles: Tensor) -> Tensor:
    """(B, 3) angles (rx, ry, rz) in radians → (B, 3, 3) ``R = Rx·Ry·Rz`` (SfMLearner's euler2mat)."""
    rx, ry, rz = angles.unbind(-1)
    zeros, ones = torch.zeros_like(rx), torch.ones_like(rx)
    cx, sx, cy, sy, cz, sz = rx.cos(), rx.sin(), ry.cos(), ry.sin(), rz.cos(), rz.sin()
    Rx = torch.stack([ones, zeros, zeros, zeros, cx, -sx, zeros, sx, cx], -1).view(-1, 3, 3)
    Ry = torch.stack([cy, zeros, sy, zeros, ones, zeros, -sy, zeros, cy], -1).view(-1, 3, 3)
    Rz = torch.stack([cz, -sz, zeros, sz, cz, zeros, zeros, zeros, ones], -1).view(-1, 3, 3)
    return Rx @ Ry @ Rz


def axis_angle_to_matrix(vec: Tensor) -> Tensor:
    """(B, 3) axis·angle → (B, 3, 3) by Rodrigues' formula (Monodepth2's rot_from_axisangle)."""
    angle = vec.norm(dim=-1, keepdim=True)
    axis = vec / (angle + 1e-7)
    c, s = angle.cos().unsqueeze(-1), angle.sin().unsqueeze(-1)
    x, y, z = axis.unbind(-1)
    zeros = torch.zeros_like(x)
    Kx = torch.stack([zeros, -z, y, z, zeros, -x, -y, x, zeros], -1).view(-1, 3, 3)
    eye = torch.eye(3, dtype=vec.dtype, device=vec.device).expand_as(Kx)
    outer = axis.unsqueeze(-1) * axis.unsqueeze(-2)
    return c * eye + s * Kx + (1 - c) * outer


def pose_vec_to_mat(vec: Tensor, rotation: str = "euler") -> Tensor:
    """(B, 6) ``[tx, ty, tz, r1, r2, r3]`` (translation first, as SfMLearner) → (B, 4, 4)."""
    t, r = vec[:, :3], vec[:, 3:]
    R = euler_to_matrix(r) if rotation == "euler" else axis_angle_to_matrix(r)
    T = torch.zeros(vec.shape[0], 4, 4, dtype=vec.dtype, device=vec.device)
    T[:, :3, :3] = R
    T[:, :3, 3] = t
    T[:, 3, 3] = 1.0
    return T


def pixel_grid(h: int, w: int, dtype=torch.float32, device=None) -> Tensor:
    """(3, h·w) homogeneous pixel coordinates [u, v, 1], row-major."""
    v, u = torch.meshgrid(torch.arange(h, dtype=dtype, device=device),
                          torch.arange(w, dtype=dtype, device=device), indexing="ij")
    return torch.stack([u.reshape(-1), v.reshape(-1), torch.ones(h * w, dtype=dtype, device=device)])


def project_target_pixels(depth: Tensor, T: Tensor, K: Tensor, eps: float = 1e-3) -> tuple[Tensor, Tensor]:
    """Where each target pixel lands in the source image: (u, v) as (B, H, W, 2) pixels, and the
    mask (B, 1, H, W) of points in front of the source camera."""
    b, _, h, w = depth.shape
    pix = pixel_grid(h, w, depth.dtype, depth.device)                      # (3, N)
    cam = (torch.linalg.inv(K) @ pix) * depth.reshape(b, 1, -1)             # (B, 3, N)
    cam = torch.cat([cam, torch.ones_like(cam[:, :1])], 1)                  # (B, 4, N)
    proj = (K @ T[:, :3, :]) @ cam                                          # (B, 3, N)
    z = proj[:, 2:3]
    uv = proj[:, :2] / z.clamp(min=eps)
    return uv.permute(0, 2, 1).reshape(b, h, w, 2), (z > eps).reshape(b, 1, h, w)


def _normalise(uv: Tensor, h: int, w: int) -> Tensor:
    """Pixel coordinates → grid_sample's [-1, 1] (align_corners=True: centres of the edge pixels)."""
    return torch.stack([2 * uv[..., 0] / max(w - 1, 1) - 1, 2 * uv[..., 1] / max(h - 1, 1) - 1], -1)


def inverse_warp(source: Tensor, depth: Tensor, T: Tensor, K: Tensor, padding: str = "border") -> tuple[Tensor, Tensor]:
    """Reconstruct the target view from ``source`` (B, C, H, W) with the target's ``depth``
    (B, 1, H, W), the pose ``T`` target→source (B, 4, 4) and intrinsics ``K`` (B, 3, 3) of
    this resolution. Returns the warped image and the validity mask (B, 1, H, W): the pixel
    projects in front of the source camera and inside its image."""
    h, w = depth.shape[-2:]
    uv, front = project_target_pixels(depth, T, K)
    tol = 1e-3                                                               # px: float error at the edges
    inside = ((uv[..., 0] >= -tol) & (uv[..., 0] <= w - 1 + tol)
              & (uv[..., 1] >= -tol) & (uv[..., 1] <= h - 1 + tol)).unsqueeze(1)
    warped = F.grid_sample(source, _normalise(uv, h, w), mode="bilinear", padding_mode=padding, align_corners=True)
    return warped, front & inside


def horizontal_warp(image: Tensor, offset: Tensor, padding: str = "border") -> tuple[Tensor, Tensor]:
    """Sample ``image`` (B, C, H, W) at ``x + offset·W`` pixels along each row (Monodepth's
    bilinear_sampler_1d_h; ``offset`` (B, 1, H, W) a fraction of the width). Returns the image
    and the mask of samples inside the image."""
    b, _, h, w = image.shape
    v, u = torch.meshgrid(torch.arange(h, dtype=image.dtype, device=image.device),
                          torch.arange(w, dtype=image.dtype, device=image.device), indexing="ij")
    x = u.unsqueeze(0) + offset[:, 0] * w                                   # (B, H, W)
    uv = torch.stack([x, v.unsqueeze(0).expand_as(x)], -1)
    warped = F.grid_sample(image, _normalise(uv, h, w), mode="bilinear", padding_mode=padding, align_corners=True)
    return warped, ((x >= -1e-3) & (x <= w - 1 + 1e-3)).unsqueeze(1)


def scale_intrinsics(K: Tensor, from_hw: tuple[int, int], to_hw: tuple[int, int]) -> Tensor:
    """Intrinsics of a resized image (pixel centres at integers: ``c' = (c + 0.5)·s - 0.5``)."""
    sy, sx = to_hw[0] / from_hw[0], to_hw[1] / from_hw[1]
    K = K.clone()
    K[:, 0, 0] *= sx
    K[:, 1, 1] *= sy
    K[:, 0, 2] = (K[:, 0, 2] + 0.5) * sx - 0.5
    K[:, 1, 2] = (K[:, 1, 2] + 0.5) * sy - 0.5
    return K
