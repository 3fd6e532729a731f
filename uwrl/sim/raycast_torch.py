"""The raycast renderer in torch (``sim.raycast_backend=torch``): :mod:`uwrl.sim.raycast`'s images on any
torch device, for a GPU.

Why a different layout from the NumPy/numba trace: a GPU wants few, large, branch-free kernels, not the
CPU trace's per-column occluder bookkeeping. So the work is dense passes over padded tensors:
    1. culling, per (primitive, column): the primitive's horizontal bounding circle meets the column's fan
       of horizontal directions within reach (the CPU trace's test, as cosines, with slack: an extra pair
       only traces misses). Primitives: each scene's circles and rectangles, and its rocks, whose spheres
       are then tested one by one in the kept columns.
    2. per kept (primitive, column) pair: every row's exact entry depth in float32 (per-pair factors in
       float64, as the CPU trace forms them; a sphere only on the rows it can touch), packed with the body
       id into one int64 (float bits high, id low: a positive float's bits order like its value), so one
       ``scatter_reduce(amin)`` per pixel keeps the nearest surface and its id together, at full float32
       precision. Pairs go in chunks of ``pixel_budget`` pixels to bound memory.
The seafloor is its box and mesh prisms (the CPU trace's plane shortcut gives the same surface); a camera
inside a solid sees it everywhere (depth = near, its id), as there. The depth differs from the CPU trace's
by its id packing (< 2^(nbits-23) of the depth, which it truncates) and float32 rounding: ids differ where
two surfaces lie within that of each other, and a surface within that past far is a hit at far there, a
miss here.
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
        self.rock_q, self.rock_bound = cat("rock_q").reshape(-1, 2), cat("rock_bound")
        s_off = np.cumsum([0] + [len(g.spheres) for g in geoms])
        self.rock_s = torch.as_tensor(np.concatenate([np.asarray(g.rock_s, np.int64).reshape(-1, 2) + o
                                                      for g, o in zip(geoms, s_off)]), device=device)
        kind, p_env = np.concatenate([g.kind for g in geoms]), self.p_env.cpu().numpy()
        r_env = np.repeat(np.arange(len(geoms)), [len(g.rock_q) for g in geoms])
        self.circles = _table(np.flatnonzero(kind == _CIRCLE), p_env, len(geoms), device)
        self.rects = _table(np.flatnonzero(kind != _CIRCLE), p_env, len(geoms), device)
        self.rocks = _table(np.arange(len(r_env)), r_env, len(geoms), device)


def _table(idx: np.ndarray, env: np.ndarray, B: int, device) -> torch.Tensor:
    """(B, n) rows idx of each scene (-1 pads): per-scene primitives broadcast against the scene's columns."""
    e = env[idx]
    count = np.bincount(e, minlength=B)
    out = np.full((B, int(count.max(initial=0))), -1, np.int64)
    out[e, np.arange(len(idx)) - np.repeat(np.cumsum(count) - count, count)] = idx   # idx sorted by scene
    return torch.as_tensor(out, device=device)


def _keep_nearest(best: torch.Tensor, pix: torch.Tensor, t: torch.Tensor, body: torch.Tensor) -> None:
    """best.flat[pix] = min(best.flat[pix], key(t, body)): depths t (n, L) >= 0 (inf = miss) of body (n,) at
    flat pixel indices pix (n, L); the key's high half is the depth's bits, its low half body id + 1."""
    key = (t.view(torch.int32).to(torch.int64) << 32) | (body + 1)[:, None]
    best.view(-1).scatter_reduce_(0, pix.reshape(-1), key.reshape(-1), reduce="amin")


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
        for table, trace in ((sc.circles, self._circles), (sc.rects, self._rects)):
            if table.numel():
                k, j = self._cull(table, sc.q, sc.bound, C, cols)
                self._trace(best, k, j, sc.body, lambda k, j, e: trace(sc, k, j, e, C, cols))
        if sc.rocks.numel():
            self._trace_spheres(best, sc, *self._sphere_pairs(sc, C, cols), C, cols)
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
        """Per column (B*W rows): its ray base P (d = P + y Q), fan of horizontal directions (``fan``, (B, W)
        each: horizontal reach, vertical-ray flag, half width, cos/sin of the mid direction, cos/sin of the half
        width) and |d_h|^2, |d|^2 coefficients in y; per camera Q."""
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
        mid, hw = at + 0.5 * span, 0.5 * span.abs()
        return {"P": P, "Q": Q, "fan": (reach, degenerate, hw, torch.cos(mid), torch.sin(mid), torch.cos(hw), torch.sin(hw)),
                "Ah": Ah.float(), "A3": A3, "Pz": P[:, 2].float(), "Qz": Qe[:, 2].float()}

    @staticmethod
    def _meets(dx, dy, bound, fan) -> torch.Tensor:
        """Does the horizontal circle (centre at dx, dy from the camera, radius ``bound``) meet the column's fan
        within reach? The CPU trace's test |angle - mid| <= half width + asin(bound / dist), as cosines (no
        atan2, no wrap), with slack: a few extra pairs only trace misses."""
        reach, degenerate, hw, mc, ms, ch, sh = fan
        dist = torch.hypot(dx, dy)
        inv = 1.0 / dist.clamp_min(1e-12)
        sd = (bound * inv).clamp(max=1.0)                                 # sin and cos of the circle's half angle
        cd = torch.sqrt(1.0 - sd * sd)
        wide = (dist <= bound) | (torch.asin(sd) + hw >= math.pi - 1e-9) | degenerate
        return ((dist - bound) <= reach) & (wide | ((dx * mc + dy * ms) * inv >= ch * cd - sh * sd - 1e-9))

    def _cull(self, table, q, bound, C, cols):
        """(primitive, column) pairs of the padded per-scene ``table`` whose bounding circle meets the column's
        fan: primitive rows (B, n, 1) against the scene's columns (B, 1, W), then the kept ones' flat indices."""
        valid = table >= 0
        t = table.clamp_min(0)
        d = q[t] - C[:, None, :2]
        b = torch.where(valid, bound[t], -math.inf)[..., None]             # a pad meets nothing
        fan = tuple(f[:, None, :] for f in cols["fan"])
        ok = self._meets(d[..., 0:1], d[..., 1:2], b, fan)
        bb, kk, uu = torch.nonzero(ok, as_tuple=True)
        return t[bb, kk], bb * self.W + uu

    def _sphere_pairs(self, sc, C, cols):
        """(sphere, column) pairs: the rocks' bounding circles culled per column as the prisms, then each kept
        rock's spheres tested one by one."""
        rk, rj = self._cull(sc.rocks, sc.rock_q, sc.rock_bound, C, cols)
        s0 = sc.rock_s[rk, 0]
        cnt = sc.rock_s[rk, 1] - s0
        rep = torch.repeat_interleave(torch.arange(len(rk), device=C.device), cnt)
        k = s0[rep] + torch.arange(len(rep), device=C.device) - (torch.cumsum(cnt, 0) - cnt)[rep]
        j = rj[rep]
        d = sc.spheres[k, :2] - C[j // self.W, :2]
        keep = self._meets(d[:, 0], d[:, 1], sc.spheres[k, 3], tuple(f.reshape(-1)[j] for f in cols["fan"]))
        return k[keep], j[keep]

    def _trace(self, best, k, j, body, trace):
        """Trace the (primitive k, column j) pairs in chunks of ``pixel_budget`` pixels; keep each pixel's
        nearest (depth, id) in ``best``."""
        H = self.H
        step = max(1, self.pixel_budget // H)
        for s in range(0, k.numel(), step):
            kk, jj = k[s:s + step], j[s:s + step]
            t = trace(kk, jj, jj // self.W)                                # (n, H) float32, inf = miss
            _keep_nearest(best, jj[:, None] * H + torch.arange(H, device=t.device), t, body[kk])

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
        disc = bq * bq - a * kk
        s = torch.sqrt(disc.clamp_min(0.0))                               # (a CPU's sqrt of a negative is ~10x slower)
        return self._zslab(-(s + bq) / a, (s - bq) / a, j, e, sc.zt[k], sc.zb[k], C, cols, disc >= 0)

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

    def _trace_spheres(self, best, sc, k, j, C, cols):
        """Sphere pairs on the rows they can touch only (a sphere spans a few rows of a column): the rows
        whose ray line passes within r of the centre, al + 2 be y + ga y^2 <= 0 (as the CPU trace bounds
        them, a row of margin each side), pairs sorted by their row count and chunked by ``pixel_budget``."""
        H, cam = self.H, self.camera
        S, e = sc.spheres[k], j // self.W
        w = S[:, :3] - C[e]
        P, Q, A3 = cols["P"][j], cols["Q"][e], cols["A3"][j]
        wP, wQ = torch.linalg.cross(w, P), torch.linalg.cross(w, Q)
        r2 = S[:, 3] ** 2
        al = (wP * wP).sum(1) - r2 * A3[:, 0]
        be = (wP * wQ).sum(1) - r2 * 0.5 * A3[:, 1]
        ga = (wQ * wQ).sum(1) - r2 * A3[:, 2]
        disc = be * be - al * ga
        sq = torch.sqrt(disc.clamp_min(0.0))
        bounded = ga > 0                                                  # else the rows are unbounded: all
        lo = torch.where(bounded, torch.floor((-be - sq) / ga * cam.fy + cam.cy) - 1, 0.0)
        hi = torch.where(bounded, torch.ceil((-be + sq) / ga * cam.fy + cam.cy) + 2, float(H))
        lo, hi = lo.nan_to_num(0.0).clamp(0, H).long(), hi.nan_to_num(float(H)).clamp(0, H).long()
        n_rows = torch.where(bounded & (disc < 0), 0, hi - lo)
        n_rows, order = torch.sort(n_rows)
        keep = order[n_rows > 0]
        k, j, e, lo, n_rows = k[keep], j[keep], e[keep], lo[keep], n_rows[n_rows > 0]
        L = n_rows.cpu().numpy()
        s = 0
        while s < len(L):           # chunks of pairs whose longest row span times their count fits the budget
            e_ = s + max(1, int(np.searchsorted((np.arange(1, len(L) - s + 1)) * L[s:], self.pixel_budget, "right")))
            sl = slice(s, e_)
            span = torch.arange(int(L[e_ - 1]), device=C.device)
            rows = lo[sl, None] + span                                    # (n, L) rows, past hi masked
            valid = span < n_rows[sl, None]
            rows = rows.clamp(max=H - 1)
            t = self._spheres(sc.spheres[k[sl]], j[sl], e[sl], C, cols, self.y32[0][rows])
            _keep_nearest(best, j[sl, None] * H + rows, torch.where(valid, t, math.inf), sc.s_body[k[sl]])
            s = e_

    def _spheres(self, S, j, e, C, cols, y):
        """Entry depth (n, L) into the spheres S (n, 4: north, east, down, r) of the rays at y_v ``y`` (n, L)."""
        w = S[:, :3] - C[e]
        P, Q, A3 = cols["P"][j], cols["Q"][e], cols["A3"][j].float()
        b0 = y * (w * Q).sum(1).float()[:, None] + (w * P).sum(1).float()[:, None]
        aa = (y * A3[:, 2:3] + A3[:, 1:2]) * y + A3[:, 0:1]               # |d|^2 per row
        kk = ((w * w).sum(1) - S[:, 3] ** 2).float()[:, None]
        disc = b0 * b0 - aa * kk
        t = (b0 - torch.sqrt(disc.clamp_min(0.0))) / aa                   # (a CPU's sqrt of a negative is ~10x slower)
        return torch.where((t >= 0) & (disc >= 0), t, math.inf)           # NaN compares False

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
