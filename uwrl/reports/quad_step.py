"""Quadrotor controller figures (issue 16 §2) and the batched model's throughput (§8).

    python -m uwrl.reports.quad_step                # figures + docs/quad_step_response.png
    python -m uwrl.reports.quad_step --bench        # drone-steps/s at 1, 16, 256, 1024 drones, one thread

Figures, per airframe, on the batched model (no ground effect, 2 m up): a 1 m step north and one up
(overshoot, 2 % settling time), a 90 deg yaw step (height lost), a 1.5 m/s line 29 deg east of north
(largest cross-track distance over 6 s), a 2 m/s cross-wind (hold error after 15 s). Throughput: model + controller, a drone-step being one physics
step (240 Hz) and the controller running every 5th (48 Hz), timed over ``--seconds`` of wall clock.
"""
from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")   # one thread: the figure is per core

import numpy as np  # noqa: E402

from uwrl.control.quadrotor import QuadrotorController  # noqa: E402
from uwrl.sim.frames import quat_to_euler  # noqa: E402
from uwrl.sim.quadrotor import QuadrotorModel, load_airframe  # noqa: E402

START = np.array([0.0, 0.0, -2.0])
LINE = np.array([math.cos(0.5), math.sin(0.5), 0.0])


def fly(name: str, seconds: float, refs, wind=None):
    m = QuadrotorModel(load_airframe(name), 1, ground_effect=False)
    m.reset(position=START)
    if wind is not None:
        m.wind[:] = wind
    c = QuadrotorController(m.airframe, 1, m.control_dt)
    t, pos, yaw = [], [], []
    for k in range(int(round(seconds * m.control_hz))):
        s = m.state()
        mode, kw = refs(k * m.control_dt)
        m.step(getattr(c, mode)(s, **kw))
        t.append((k + 1) * m.control_dt)
        pos.append(m.position[0].copy())
        yaw.append(quat_to_euler(m.quat)[0, 2])
    return np.array(t), np.array(pos), np.array(yaw)


def step_metrics(x, target, start, t):
    e = (x - start) / (target - start)
    outside = np.flatnonzero(np.abs(e - 1.0) > 0.02)
    return max(0.0, float(e.max()) - 1.0), (0.0 if outside.size == 0 else float(t[outside[-1]]))


def figures(name: str) -> dict:
    out = {}
    for label, axis in (("north", 0), ("up", 2)):
        target = START.copy()
        target[axis] += 1.0 if axis == 0 else -1.0
        t, pos, _ = fly(name, 5.0, lambda _t: ("position", {"position_ref": target, "yaw": 0.0}))
        os_, ts = step_metrics(pos[:, axis], target[axis], START[axis], t)
        others = [i for i in range(3) if i != axis]
        out[f"step_{label}"] = {"overshoot": os_, "settling_s": ts,
                                "cross_axis_max_m": float(np.abs(pos[:, others] - START[others]).max()),
                                "t": t, "x": np.abs(pos[:, axis] - START[axis])}
    t, pos, yaw = fly(name, 4.0, lambda _t: ("position", {"position_ref": START, "yaw": math.pi / 2}))
    out["yaw90"] = {"height_loss_max_m": float(np.abs(pos[:, 2] - START[2]).max()),
                    "settling_s": step_metrics(yaw, math.pi / 2, 0.0, t)[1],
                    "yaw_final_deg": math.degrees(yaw[-1]), "t": t, "yaw": yaw, "dz": -(pos[:, 2] - START[2])}
    t, pos, _ = fly(name, 6.0, lambda _t: ("position", {"position_ref": START + 1.5 * _t * LINE, "yaw": 0.0,
                                                        "velocity_ff": 1.5 * LINE}))
    r = pos - START
    cross = np.linalg.norm(r - np.outer(r @ LINE, LINE), axis=1)
    out["line"] = {"cross_track_max_m": float(cross.max()), "along_lag_m": float(1.5 * t[-1] - r[-1] @ LINE),
                   "t": t, "cross": cross}
    t, pos, _ = fly(name, 15.0, lambda _t: ("position", {"position_ref": START, "yaw": 0.0}), wind=[0.0, 2.0, 0.0])
    out["wind"] = {"hold_error_final_m": float(np.linalg.norm(pos[-1] - START)),
                   "hold_error_max_m": float(np.linalg.norm(pos - START, axis=1).max())}
    return out


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(10, 7))
    for name, r in results.items():
        for a, key, title in ((ax[0, 0], "step_north", "1 m step north"), (ax[0, 1], "step_up", "1 m step up")):
            d = r[key]
            a.plot(d["t"], d["x"], label=f"{name}: overshoot {100 * d['overshoot']:.1f} %, 2 % in {d['settling_s']:.2f} s")
            a.set_title(title)
        y = r["yaw90"]
        ax[1, 0].plot(y["t"], np.degrees(y["yaw"]), label=f"{name}: yaw (deg), 2 % in {y['settling_s']:.2f} s")
        ax[1, 0].plot(y["t"], 1000 * y["dz"], "--", label=f"{name}: height change (mm), max {1000 * y['height_loss_max_m']:.1f}")
        ln = r["line"]
        ax[1, 1].plot(ln["t"], 100 * ln["cross"], label=f"{name}: max {100 * ln['cross_track_max_m']:.1f} cm")
    for a in ax[0]:
        a.axhline(1.0, color="k", lw=0.5)
        a.fill_between([0, 5], 0.98, 1.02, color="k", alpha=0.08)
        a.set_xlabel("t (s)")
        a.set_ylabel("displacement (m)")
    ax[1, 0].set_title("90 deg yaw step")
    ax[1, 0].set_xlabel("t (s)")
    ax[1, 1].set_title("1.5 m/s line, 29 deg east of north: cross-track")
    ax[1, 1].set_xlabel("t (s)")
    ax[1, 1].set_ylabel("cm")
    for a in ax.ravel():
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    fig.suptitle("uwrl.control.quadrotor on the batched model (240 Hz physics, 48 Hz control)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def bench(sizes=(1, 16, 256, 1024), seconds: float = 3.0, airframe: str = "cf2x", controller: bool = True) -> dict:
    """Drone-steps/s per batch size; ``controller=False`` steps the model alone at hover speed."""
    af = load_airframe(airframe)
    out = {}
    for n in sizes:
        m = QuadrotorModel(af, n)
        m.reset(position=np.tile(START, (n, 1)))
        c = QuadrotorController(af, n, m.control_dt)
        ref = np.tile(START + [1.0, 0.5, -0.5], (n, 1))
        hover = np.full((n, 4), af.omega_hover)
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            m.step(c.position(m.state(), ref, yaw=0.3) if controller else hover)
            steps += m.substeps
        out[n] = steps * n / (time.perf_counter() - t0)
    return out


def bench_body(seconds: float = 3.0) -> float:
    """Control steps per second of one drone in a forest scene (QuadrotorSim: PyBullet body and contacts,
    5 physics steps a control step, hover command, no camera)."""
    from uwrl.sim.quadrotor import make_quadrotor

    with make_quadrotor({"scene": {"kind": "forest", "texture": False}}) as sim:
        cmd = sim.rotor
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            sim.step(cmd)
            steps += 1
        return steps / (time.perf_counter() - t0)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", action="store_true", help="throughput instead of the figures")
    ap.add_argument("--seconds", type=float, default=3.0, help="wall time per batch size (bench)")
    ap.add_argument("--out", default="docs/quad_step_response.png", help="figure path")
    args = ap.parse_args(argv)
    if args.bench:
        r = bench(seconds=args.seconds)
        bare = bench(seconds=args.seconds, controller=False)
        for n, v in r.items():
            print(f"{n:5d} drones: {v:10.0f} drone-steps/s  ({v / r[1]:.0f}x one drone); model alone {bare[n]:.0f}")
        hz = bench_body(args.seconds)
        print(f"QuadrotorSim (forest, PyBullet body): {hz:.0f} control steps/s ({1000 / hz:.2f} ms each)")
        return
    results = {name: figures(name) for name in ("cf2x", "generic_quad")}
    for name, r in results.items():
        print(f"{name}: step north overshoot {100 * r['step_north']['overshoot']:.2f} %, 2 % settling "
              f"{r['step_north']['settling_s']:.2f} s (height moved {100 * r['step_north']['cross_axis_max_m']:.2f} cm); "
              f"step up overshoot {100 * r['step_up']['overshoot']:.2f} %, settling {r['step_up']['settling_s']:.2f} s; "
              f"90 deg yaw: height {100 * r['yaw90']['height_loss_max_m']:.2f} cm, 2 % settling "
              f"{r['yaw90']['settling_s']:.2f} s, yaw {r['yaw90']['yaw_final_deg']:.1f} deg at 4 s; line 1.5 m/s: cross-track max {100 * r['line']['cross_track_max_m']:.2f} cm, "
              f"lag {100 * r['line']['along_lag_m']:.1f} cm; 2 m/s cross-wind: hold error "
              f"{1000 * r['wind']['hold_error_final_m']:.2f} mm after 15 s (max {100 * r['wind']['hold_error_max_m']:.1f} cm)")
    plot(results, Path(args.out))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
