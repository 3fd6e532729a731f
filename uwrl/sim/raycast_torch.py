"""The raycast renderer in torch (``sim.raycast_backend=torch``): :mod:`uwrl.sim.raycast`'s images on any
torch device, for a GPU.

Why a different layout from the NumPy/numba trace: a GPU wants few, large, branch-free kernels, not the
CPU trace's per-column occluder bookkeeping and ragged row lists. So the work is two dense passes:
    1. culling, per (primitive, column): the primitive's horizontal bounding circle meets the column's fan
       of horizontal directions within reach (the same exact test as the CPU trace's pairs); a pixel is
       never touched by a primitive that fails it. Primitives are the prisms' circles and rectangles and
       every rock sphere, of all B scenes concatenated (each row knows its camera).
    2. per kept (primitive, column) pair: every row's exact entry depth in float32 (per-pair factors in
       float64, as the CPU trace forms them), packed with the body id into one int64 (float bits high, id
       low: a positive float's bits order like its value), so one ``scatter_reduce(amin)`` per pixel keeps
       the nearest surface and its id together, at full float32 precision. Pairs go in chunks of
       ``pixel_budget`` pixels to bound memory.
The seafloor is its box and mesh prisms (the CPU trace's plane shortcut gives the same surface); a camera
inside a solid sees it everywhere (depth = near, its id), as there. The depth differs from the CPU trace's
by its id packing (< 2^(nbits-23) of the depth) and float32 rounding; ids differ where two surfaces lie
within that of each other.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import torch

from .camera import Camera

__all__ = ["TorchRaycaster"]

_CIRCLE = 0          # RaycastGeometry.kind of a circular footprint (else a rectangle)
_INF_BITS = 0x7F800000 << 32   # +inf, id 0 (nothing): the key of an empty pixel


def _wrap(a: torch.Tensor) -> torch.Tensor:
    return torch.remainder(a + math.pi, 2.0 * math.pi) - math.pi


class _Scenes:
    """B scenes' primitives concatenated on the device (float64 geometry; built once per batch of scenes)."""

    def __init__(self, geoms: Sequence, device: torch.device):
        def cat(k, dt=np.float64):
            return torch.as_tensor(np.concatenate([np.asarray(getattr(g, k), dt) for g in geoms]), device=device)

        env = lambda k: torch.as_tensor(np.repeat(np.arange(len(geoms)), [len(getattr(g, k)) for g in geoms]),  # noqa: E731
                                        device=device)
        self.p_env, self.q, self.kind = env("q"), cat("q").reshape(-1, 2), cat("kind", np.int64)
        self.half, self.axis = cat("half").reshape(-1, 2), cat("axis").reshape(-1, 2)
        self.zt, self.zb, self.bound = cat("zt"), cat("zb"), cat("bound")
        self.body, self.floor_like = cat("body", np.int64), cat("floor_like", bool)
        self.s_env, self.spheres, self.s_body = env("spheres"), cat("spheres").reshape(-1, 4), cat("sphere_body", np.int64)
        self.circles = torch.nonzero(self.kind == _CIRCLE).flatten()
        self.rects = torch.nonzero(self.kind != _CIRCLE).flatten()


class TorchRaycaster:
    """``render(geoms, C, Rm)``: B :class:`~uwrl.sim.raycast.RaycastGeometry` scenes seen by cameras at optical
    centres C (B, 3) NED with optical->NED rotations Rm (B, 3, 3) -> NumPy (B, H, W) ``depth``, ``range``,
    ``segmentation``, ``hit`` (into ``out``'s arrays when given). ``render_tensors``: the same on the device.
    ``pixel_budget``: pixels traced per chunk of pairs (default: ~16 M on a GPU, 256 k on a CPU, to stay in
    its caches)."""

    def __init__(self, camera: Camera, device: str | torch.device = "cpu", pixel_budget: int | None = None):
        self.camera = cam = camera
        self.device = dev = torch.device(device)
        self.pixel_budget = int(pixel_budget or (1 << 24 if dev.type == "cuda" else 1 << 18))
        self.H, self.W = cam.height, cam.width
        y = cam.rays[:, 0, 1].astype(np.float64)
        self.x = torch.as_tensor(cam.rays[0, :, 0].astype(np.float64), device=dev)     # (W,) x_u
        self.y0, self.y1 = float(y[0]), float(y[-1])
        self.y32 = torch.as_tensor(y.astype(np.float32), device=dev)[None]              # (1, H): pixels are (pairs, rows)
        self.yy32 = torch.as_tensor((y * y).astype(np.float32), device=dev)[None]
        self.ray_norm = torch.as_tensor(cam.ray_norm, device=dev)
        self.near, self.far = float(cam.near), float(cam.far)
        self._scenes: tuple = ((), None)      # the last batch's geometries and their device tensors

    # ------------------------------------------------------------------ public
    def render(self, geoms: Sequence, C: np.ndarray, Rm: np.ndarray, out: dict | None = None) -> dict[str, np.ndarray]:
        res = self.render_tensors(geoms, C, Rm)
        if out is None:
            return {k: v.cpu().numpy() for k, v in res.items()}
        for k, v in res.items():          # device -> the caller's arrays: no fresh host pages per frame
            torch.from_numpy(out[k]).copy_(v)
        return out

    @torch.no_grad()
    def render_tensors(self, geoms: Sequence, C: np.ndarray, Rm: np.ndarray) -> dict[str, torch.Tensor]:
        dev, H, W, B = self.device, self.H, self.W, len(geoms)
        last, sc = self._scenes
        if len(last) != B or any(a is not b for a, b in zip(last, geoms)):
            sc = _Scenes(geoms, dev)
            self._scenes = (tuple(geoms), sc)
        C = torch.as_tensor(np.asarray(C, np.float64), device=dev)
        Rm = torch.as_tensor(np.asarray(Rm, np.float64), device=dev)
        cols = self._columns(C, Rm)
        best = torch.full((B * W, H), _INF_BITS, dtype=torch.int64, device=dev)   # per column, its rows
        for idx, trace in ((sc.circles, self._circles), (sc.rects, self._rects)):
            if idx.numel():
                self._pairs(best, cols, C, sc.q[idx], sc.bound[idx], sc.p_env[idx], sc.body[idx],
                            lambda k, j, e: trace(sc, idx[k], j, e, C, cols))
        if len(sc.spheres):
            self._pairs(best, cols, C, sc.spheres[:, :2], sc.spheres[:, 3], sc.s_env, sc.s_body,
                        lambda k, j, e: self._spheres(sc.spheres[k], j, e, C, cols))
        best = best.view(B, W, H).transpose(1, 2).contiguous()
        depth = (best >> 32).to(torch.int32).view(torch.float32)
        hit = depth <= self.far
        seg = torch.where(hit, (best & 0xFFFFFFFF).to(torch.int32) - 1, -1).to(torch.int32)
        depth = depth.clamp(self.near, self.far)
        inside = self._inside(sc, C, B)[:, None, None]                 # a camera inside a solid sees it at near
        solid = inside >= 0
        depth = torch.where(solid, self.near, depth)
        seg = torch.where(solid, inside.to(torch.int32), seg)
        hit = hit | solid
        return {"depth": depth, "range": torch.where(hit, depth * self.ray_norm, math.inf), "segmentation": seg, "hit": hit}

    # ----------------------------------------------------------------- tracing
    def _columns(self, C: torch.Tensor, Rm: torch.Tensor) -> dict[str, torch.Tensor]:
        """Per column (B*W rows): its ray base P (d = P + y Q), fan of horizontal directions (mid angle,
        half width, vertical-ray flag, horizontal reach) and |d_h|^2, |d|^2 coefficients in y; per camera Q."""
        B, W = C.shape[0], self.W
        R0, Q, R2 = Rm[:, :, 0], Rm[:, :, 1], Rm[:, :, 2]
        Pc = self.x[None, :, None] * R0[:, None, :] + R2[:, None, :]             # (B, W, 3)
        Et = Pc[..., :2] + self.y0 * Q[:, None, :2]
        Eb = Pc[..., :2] + self.y1 * Q[:, None, :2]
        Qh2 = (Q[:, :2] ** 2).sum(1)[:, None]
        ys = (-(Pc[..., :2] * Q[:, None, :2]).sum(-1) / Qh2.clamp_min(1e-300)).clamp(self.y0, self.y1)
        degenerate = torch.linalg.norm(Pc[..., :2] + ys[..., None] * Q[:, None, :2], dim=-1) < 1e-6
        reach = self.far * torch.maximum(torch.linalg.norm(Et, dim=-1), torch.linalg.norm(Eb, dim=-1))
        at, ab = torch.atan2(Et[..., 1], Et[..., 0]), torch.atan2(Eb[..., 1], Eb[..., 0])
        span = _wrap(ab - at)
        P = Pc.reshape(B * W, 3)
        Qe = Q.repeat_interleave(W, 0)
        Ah = torch.stack([P[:, 0] ** 2 + P[:, 1] ** 2, 2 * (P[:, 0] * Qe[:, 0] + P[:, 1] * Qe[:, 1]),
                          Qe[:, 0] ** 2 + Qe[:, 1] ** 2], 1)
        A3 = torch.stack([(P * P).sum(1), 2 * (P * Qe).sum(1), (Qe * Qe).sum(1)], 1)
        return {"P": P, "Q": Q, "mid": at + 0.5 * span, "hw": 0.5 * span.abs(), "degenerate": degenerate,
                "reach": reach, "Ah": Ah.float(), "A3": A3.float(), "Pz": P[:, 2].float(), "Qz": Qe[:, 2].float()}

    def _pairs(self, best, cols, C, q, bound, env, body, trace):
        """Cull (primitive, column) pairs by bounding circle, trace the kept ones in chunks, keep each
        pixel's nearest (depth, id) in ``best``."""
        W, H = self.W, self.H
        m = q - C[env, :2]
        dist = torch.hypot(m[:, 0], m[:, 1])
        inside = dist <= bound
        delta = torch.where(inside, math.pi, torch.asin((bound / dist.clamp_min(1e-12)).clamp(max=1.0)))
        ang = torch.atan2(m[:, 1], m[:, 0])
        ok = ((dist - bound)[:, None] <= cols["reach"][env]) & (
            (_wrap(ang[:, None] - cols["mid"][env]).abs() <= cols["hw"][env] + delta[:, None] + 1e-9)
            | cols["degenerate"][env])
        k, u = torch.nonzero(ok, as_tuple=True)
        step = max(1, self.pixel_budget // H)
        for s in range(0, k.numel(), step):
            kk, uu = k[s:s + step], u[s:s + step]
            e = env[kk]
            j = e * W + uu
            t = trace(kk, j, e)                                           # (n, H) float32, inf = miss
            key = (t.view(torch.int32).to(torch.int64) << 32) | (body[kk] + 1)[:, None]
            best.scatter_reduce_(0, j[:, None].expand(-1, H), key, reduce="amin")

    def _zslab(self, t_in, t_out, j, e, zt, zb, C, cols, ok=None):
        """Clip the footprint's entry/exit (n, H) to the depth slab [zt, zb]; inf where it misses (or ``ok``,
        the footprint's own test, fails)."""
        inv = torch.reciprocal(self.y32 * cols["Qz"][j, None] + cols["Pz"][j, None])
        za, zb = (zt - C[e, 2]).float()[:, None] * inv, (zb - C[e, 2]).float()[:, None] * inv
        t_in = torch.maximum(t_in, torch.minimum(za, zb))
        t_out = torch.minimum(t_out, torch.maximum(za, zb))
        hit = (t_in <= t_out) & (t_in >= 0)                               # NaN (a miss) fails both
        return torch.where(hit if ok is None else hit & ok, t_in, math.inf)

    def _circles(self, sc, k, j, e, C, cols):
        """Entry depth (n, H) of each row's ray into the vertical cylinder k[i] (footprint circle x slab)."""
        m = C[e, :2] - sc.q[k]
        P, Q, Ah = cols["P"][j], cols["Q"][e], cols["Ah"][j]
        b0 = (m[:, 0] * P[:, 0] + m[:, 1] * P[:, 1]).float()[:, None]
        b1 = (m[:, 0] * Q[:, 0] + m[:, 1] * Q[:, 1]).float()[:, None]
        kk = (m[:, 0] ** 2 + m[:, 1] ** 2 - sc.half[k, 0] ** 2).float()[:, None]
        a = self.y32 * Ah[:, 1:2] + Ah[:, 0:1] + self.yy32 * Ah[:, 2:3]   # |d_h|^2 per row
        bq = self.y32 * b1 + b0
        s = torch.sqrt(bq * bq - a * kk)
        return self._zslab(-(s + bq) / a, (s - bq) / a, j, e, sc.zt[k], sc.zb[k], C, cols)

    def _rects(self, sc, k, j, e, C, cols):
        """Entry depth (n, H) into the oriented box k[i] (footprint rectangle x slab): slabs along its axes."""
        m = C[e, :2] - sc.q[k]
        P, Q = cols["P"][j], cols["Q"][e]
        ax = sc.axis[k]
        t_in = t_out = None
        for a_, h in ((ax, sc.half[k, 0]), (torch.stack([-ax[:, 1], ax[:, 0]], 1), sc.half[k, 1])):
            o = m[:, 0] * a_[:, 0] + m[:, 1] * a_[:, 1]
            g = (self.y32 * (Q[:, 0] * a_[:, 0] + Q[:, 1] * a_[:, 1]).float()[:, None]
                 + (P[:, 0] * a_[:, 0] + P[:, 1] * a_[:, 1]).float()[:, None])
            inv = torch.reciprocal(g)
            lo, hi = (-h - o).float()[:, None] * inv, (h - o).float()[:, None] * inv
            mn, mx = torch.minimum(lo, hi), torch.maximum(lo, hi)
            t_in = mn if t_in is None else torch.maximum(t_in, mn)
            t_out = mx if t_out is None else torch.minimum(t_out, mx)
        return self._zslab(t_in, t_out, j, e, sc.zt[k], sc.zb[k], C, cols, t_in <= t_out)

    def _spheres(self, S, j, e, C, cols):
        """Entry depth (n, H) into the spheres S (n, 4: north, east, down, r)."""
        w = S[:, :3] - C[e]
        P, Q, A3 = cols["P"][j], cols["Q"][e], cols["A3"][j]
        b0 = self.y32 * (w * Q).sum(1).float()[:, None] + (w * P).sum(1).float()[:, None]
        aa = (self.y32 * A3[:, 2:3] + A3[:, 1:2]) * self.y32 + A3[:, 0:1]       # |d|^2 per row
        kk = ((w * w).sum(1) - S[:, 3] ** 2).float()[:, None]
        t = (b0 - torch.sqrt(b0 * b0 - aa * kk)) / aa
        return torch.where(t >= 0, t, math.inf)                           # NaN (a miss) compares False

    @staticmethod
    def _inside(sc: _Scenes, C: torch.Tensor, B: int) -> torch.Tensor:
        """(B,) body id of the first solid (prisms, then spheres) containing camera b's centre, -1 if none.
        Below the seafloor box's top over its footprint counts as inside it (the mesh is not a solid)."""
        out = torch.full((B,), -1, dtype=torch.int64, device=C.device)
        c = C[sc.p_env]
        m = c[:, :2] - sc.q
        o1 = m[:, 0] * sc.axis[:, 0] + m[:, 1] * sc.axis[:, 1]
        o2 = m[:, 1] * sc.axis[:, 0] - m[:, 0] * sc.axis[:, 1]
        in_fp = torch.where(sc.kind == _CIRCLE, o1 * o1 + o2 * o2 < sc.half[:, 0] ** 2,
                            (o1.abs() <= sc.half[:, 0]) & (o2.abs() <= sc.half[:, 1]))
        solid = in_fp & (sc.zt < sc.zb) & (sc.zt < c[:, 2]) & ((c[:, 2] < sc.zb) | sc.floor_like)
        hits = [(solid, sc.p_env, sc.body)]
        if len(sc.spheres):
            hits.append((((sc.spheres[:, :3] - C[sc.s_env]) ** 2).sum(1) < sc.spheres[:, 3] ** 2, sc.s_env, sc.s_body))
        for hit, env, body in hits:
            n = len(env)
            if n == 0:
                continue
            first = torch.full((B,), n, dtype=torch.int64, device=C.device).scatter_reduce_(
                0, env, torch.where(hit, torch.arange(n, device=C.device), n), reduce="amin")
            found = (first < n) & (out < 0)
            out = torch.where(found, body[first.clamp(max=n - 1)], out)
        return out
