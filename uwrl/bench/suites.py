"""``make bench``: the performance suite. Prints a table and writes ``outputs/bench/bench.json``.

Rows (DESIGN.md §6): batched arm env frames/s for 1/16/256/1024 arms against the same env
stepped one by one through Gymnasium; DQN training frames/s, uwrl against Stable-Baselines3
on ``uwrl/ArmReach-v0`` with the same network, batch, buffer, target update and gradient steps
per environment frame, in one run; the underwater obstacle env (PyBullet + Fossen, one vehicle
per process) steps/s without camera and with the camera at 416x128 and 84x84, one fresh render
per control step, each against the bare ``getCameraImage`` call at the same size in the same
run (interleaved with the env's steps, at the poses the env renders), and with 1 and 2
environments in parallel processes; the pixel-DQN learner's updates/s and training frames/s per
numeric variant (uwrl.bench.pixel_dqn, ``--pixel-dqn-only``). Every row names its settings and the machine, whose load
average is recorded: on a machine shared with other jobs the rates, and the parallel scaling
most, are not the machine's."""
from __future__ import annotations

import json
import os
import platform
import tempfile
import time
import warnings
from pathlib import Path

os.environ.setdefault("RL_WARNINGS", "False")
warnings.filterwarnings("ignore")

import numpy as np  # noqa: E402


from uwrl.threads import job_threads  # noqa: E402


def machine() -> dict:
    import torch

    cpu = platform.processor() or "unknown"
    try:
        cpu = next(ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "torch": torch.__version__, "python": platform.python_version(),
            "load_avg_1_5_15min": [round(x, 2) for x in os.getloadavg()]}


def _timed(step, min_s: float, warm_up: bool = True) -> tuple[int, float]:
    """One warm-up call, then calls for at least ``min_s`` s (and 5 calls): (calls, seconds)."""
    if warm_up:
        step()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < min_s or n < 5:
        step()
        n += 1
    return n, time.perf_counter() - t0


def _rate(step, frames_per_call: int, min_s: float) -> float:
    n, seconds = _timed(step, min_s)
    return n * frames_per_call / seconds


def _raycast_torch_rows(cam, geoms, pos, quat, bare: float, setting: str, min_s: float) -> list[dict]:
    """The raycast renderer's torch backend at batch 1 and ``len(geoms)``: on the CPU with one thread, and,
    when torch sees a GPU, on it into NumPy arrays (what the env takes) and on the device alone."""
    import torch

    from uwrl.sim.raycast import RaycastRenderer

    batch, rows = len(geoms), []
    poses = [cam.pose(pos[b], quat[b]) for b in range(batch)]
    C, Rm = np.stack([c for c, _ in poses]), np.stack([r for _, r in poses])
    gpu = torch.cuda.is_available()
    runs = [("cpu", True)] + ([("cuda", True), ("cuda", False)] if gpu else [])
    threads = torch.get_num_threads()
    for device, host in runs:
        rr = RaycastRenderer(cam, backend="torch", device=device)
        if device == "cpu":
            torch.set_num_threads(1)
        try:
            for n in (1, batch):
                if host:
                    o = rr.render(geoms[:n], pos[:n], quat[:n])
                    step = lambda: rr.render(geoms[:n], pos[:n], quat[:n], out=o)  # noqa: E731
                else:
                    def step():
                        rr._torch.render_tensors(geoms[:n], C[:n], Rm[:n])
                        torch.cuda.synchronize()
                rate = _rate(step, n, min_s)
                where = ("the CPU, one thread" if device == "cpu" else
                         f"{torch.cuda.get_device_name()}, " + ("into the previous call's NumPy output arrays"
                                                               if host else "outputs left on the device, poses given"))
                rows.append({"bench": f"raycast depth+range+ids 416x128, batch {n}, torch {device}"
                                      f"{'' if host else ' on-device'}",
                             "frames_per_s": rate, "ratio_to_bare_render": rate / bare,
                             "settings": setting + f"; backend torch on {where}"
                                                   + ("" if gpu else "; torch sees no CUDA GPU: no cuda rows")})
        finally:
            torch.set_num_threads(threads)
    if not gpu:
        print("raycast torch: torch sees no CUDA GPU, the cuda rows are skipped")
    return rows


def bench_env(sizes=(1, 16, 256, 1024), min_s: float = 2.0) -> list[dict]:
    import gymnasium as gym

    import uwrl  # noqa: F401

    threads = job_threads(0, who="bench")
    single = gym.make("uwrl/ArmReach-v0", variant="A")
    single.reset(seed=0)
    rng = np.random.default_rng(0)

    def gym_step():
        _, _, term, trunc, _ = single.step(int(rng.integers(9)))
        if term or trunc:
            single.reset()

    one_by_one = _rate(gym_step, 1, min_s)
    rows = [{"bench": "arm env, Gymnasium one by one", "arms": 1, "frames_per_s": one_by_one,
             "settings": "uwrl/ArmReach-v0 variant A, 84x84x4 uint8, random actions"}]
    for n in sizes:
        core = bench_core(["sim=arm2d", "task=arm_reach", f"threads={threads}"], n)
        core.reset()

        def step(core=core, n=n):
            _, _, term, trunc, _ = core.step(rng.integers(0, 9, n))
            done = term | trunc
            if done.any():
                core.reset(done)

        fps = _rate(step, n, min_s)
        rows.append({"bench": "arm env, batched", "arms": n, "frames_per_s": fps, "ratio_to_one_by_one": fps / one_by_one,
                     "settings": f"variant A, 84x84x4 uint8, render threads {threads}, resets included"})
    return rows


def bench_waypoint(sizes=(1, 16, 256, 1024), min_s: float = 2.0) -> list[dict]:
    """The state-only AUV waypoint core: many Girona 500s in one batched Fossen model (RK4)."""
    rng = np.random.default_rng(0)
    rows = []
    for n in sizes:
        core = bench_core(["sim=fossen", "task=underwater_waypoint"], n)
        s = core.s
        core.reset()

        def step(core=core, n=n):
            _, _, term, trunc, _ = core.step(rng.uniform(-1, 1, (n, core.n_thrusters)))
            done = term | trunc
            if done.any():
                core.reset(done)

        rows.append({"bench": "AUV waypoint env, batched Fossen model", "arms": n, "frames_per_s": _rate(step, n, min_s),
                     "settings": f"{s.vehicle}, {s.physics_hz:g} Hz RK4, {s.control_period:g} s control, "
                                 f"random thrust, resets included, 1 process"})
    return rows


OPTICS_ON = {"forward_scatter": 0.3, "blur_sigma_px": 1.5, "noise_std": 0.02, "marine_snow": 40}


def bench_core(overrides: list[str], num_envs: int = 1, seed: int = 0):
    """A task core built as training builds it (``uwrl.build.make_core``), from config overrides."""
    from uwrl.build import make_core
    from uwrl.config import compose_config

    return make_core(compose_config(overrides), num_envs, seed)


def _obstacle_core(width: int, height: int, optics: dict | None = None, render: bool = True, seed: int = 0,
                   observation: str = "rgb", extra: tuple[str, ...] = ()):
    core = bench_core(["sim=underwater", "task=underwater_obstacle", f"task.observation={observation}",
                       f"sim.camera.width={width}", f"sim.camera.height={height}", "sim.camera.segmentation=false",
                       *(f"sim.optics.{k}={v}" for k, v in (optics or {}).items()), *extra], seed=seed)
    core.render_enabled = bool(render)   # off: physics and control only (the no-camera row)
    core.reset()
    return core


def _obstacle_stepper(core, rng):
    def step():
        _, _, term, trunc, _ = core.step(rng.integers(0, core.action_space.n, core.n))
        done = term | trunc
        if done.any():
            core.reset(done)
    return step


def _camera_rates(core, rng, min_s: float, step=None) -> tuple[float, float, int]:
    """(env steps/s, bare getCameraImage calls/s, steps) measured interleaved in one loop: each env
    step (physics, controller, collision check, render, water model, observation, any reset) is
    followed by the bare PyBullet call -- the same size, renderer, flags, light, projection, scene
    and client as the env's camera -- at the pose the env has just rendered, view matrix built
    outside the timer. So both rates see the same poses (the cost of a TinyRenderer frame depends
    on what is in view: ~10 % between the start pose and the poses visited) and the same machine
    load. ``step``: the env step to time instead of the obstacle env's (it may return seconds spent
    in it that are not to be counted, e.g. building a new scene on a reset)."""
    import pybullet as p

    cam = core.camera
    flags = 0 if cam.cfg.segmentation else p.ER_NO_SEGMENTATION_MASK
    step = step or _obstacle_stepper(core, rng)

    def bare() -> float:
        view = cam.view_list(core.pos[0], core.quat[0])
        t0 = time.perf_counter()
        p.getCameraImage(cam.width, cam.height, view, cam._proj_list, lightDirection=cam._light,
                         renderer=p.ER_TINY_RENDERER, flags=flags, physicsClientId=core.sims[0].client)
        return time.perf_counter() - t0

    step()   # warm-up
    bare()
    n, t_env, t_bare, t_start = 0, 0.0, 0.0, time.perf_counter()
    while time.perf_counter() - t_start < 2 * min_s or n < 5:
        t0 = time.perf_counter()
        left_out = step() or 0.0
        t_env += time.perf_counter() - t0 - left_out
        t_bare += bare()
        n += 1
    return n / t_env, n / t_bare, n


def _threads() -> int:
    try:
        return int(next(ln.split()[1] for ln in open("/proc/self/status") if ln.startswith("Threads:")))
    except (OSError, StopIteration):
        return -1


def _obstacle_worker(args):
    """One process: a 416x128 obstacle env stepped for ``min_s`` seconds after a shared start."""
    barrier, min_s, seed = args
    core = _obstacle_core(416, 128, seed=seed)
    step = _obstacle_stepper(core, np.random.default_rng(seed))
    for _ in range(10):
        step()
    barrier.wait()
    n, t0, c0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < min_s:
        step()
        n += 1
    return n, time.perf_counter() - t0, t0, _threads(), (time.process_time() - c0) / n


def _parallel_rate(procs: int, min_s: float, worker=_obstacle_worker) -> dict:
    """``procs`` spawned processes each running ``worker((barrier, min_s, seed))`` -> (steps, seconds,
    start, OS threads, CPU s a step), started together."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    keep = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    os.environ.update({k: "1" for k in keep})     # inherited by the spawned workers before they import numpy
    try:
        with ctx.Manager() as manager, ctx.Pool(procs) as pool:
            barrier = manager.Barrier(procs)
            out = pool.map(worker, [(barrier, min_s, i) for i in range(procs)])
    finally:
        for k, v in keep.items():
            os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)
    starts = [o[2] for o in out]   # perf_counter is system-wide (CLOCK_MONOTONIC): the windows overlap
    # CPU time per step: with other load on the machine the wall rates do not show the scaling, but a
    # CPU time per step that does not grow from 1 to 2 processes says the two do not slow each other
    return {"steps_per_s": sum(n / t for n, t, *_ in out), "threads": max(o[3] for o in out),
            "start_skew_s": max(starts) - min(starts), "window_s": min(o[1] for o in out),
            "cpu_ms_per_step": [round(1e3 * o[4], 3) for o in out]}


def bench_obstacle(min_s: float = 3.0) -> list[dict]:
    """Obstacle env rows (DESIGN.md §6): steps/s without camera, with the camera at 416x128 and 84x84
    against the bare getCameraImage rate at that size (optics' blur, noise and snow off; then on),
    and 1 vs 2 parallel processes."""
    rng = np.random.default_rng(0)
    rows = []
    core = _obstacle_core(416, 128, render=False)
    base = core.s
    setting = (f"BlueROV2 Heavy, physics {core.cfg.physics_hz:g} Hz / control {core.cfg.control_hz:g} Hz, "
               f"{base.action_mode} actions (random), default scene, resets included")
    rows.append({"bench": "obstacle env, no camera", "steps_per_s": _rate(_obstacle_stepper(core, rng), 1, min_s),
                 "settings": setting + "; physics + controller + collision check only"})
    core.close()
    for w, h in ((416, 128), (84, 84)):
        core = _obstacle_core(w, h)
        fps, bare, n = _camera_rates(core, rng, min_s)
        rows.append({"bench": f"bare getCameraImage {w}x{h}", "steps_per_s": bare,
                     "settings": "PyBullet TinyRenderer, no segmentation mask, same scene, process and poses as the "
                                 "env row below (interleaved with its steps)"})
        rows.append({"bench": f"obstacle env, camera {w}x{h}", "steps_per_s": fps, "ratio_to_bare_render": fps / bare,
                     "steps": n, "settings": setting + "; uint8 RGB, water attenuation on; blur, noise and snow off"})
        core.close()
        core = _obstacle_core(w, h, optics=OPTICS_ON)
        fps, bare_on, n = _camera_rates(core, rng, min_s)
        rows.append({"bench": f"obstacle env, camera {w}x{h}, blur+noise+snow", "steps_per_s": fps,
                     "ratio_to_bare_render": fps / bare_on, "bare_render_steps_per_s": bare_on, "steps": n,
                     "settings": setting + f"; optics {OPTICS_ON}"})
        core.close()
    one = _parallel_rate(1, min_s)
    two = _parallel_rate(2, min_s)
    rows.append({"bench": "obstacle env, 1 process, camera 416x128", **one,
                 "settings": setting + "; spawned process, OMP/OpenBLAS/MKL threads 1 (threads = the process's OS threads)"})
    rows.append({"bench": "obstacle env, 2 processes, camera 416x128", **two,
                 "scaling_to_1": two["steps_per_s"] / one["steps_per_s"],
                 # what 2 otherwise idle cores would give if only the per-step CPU time counted
                 "scaling_from_cpu_time": 2 * one["cpu_ms_per_step"][0] / float(np.mean(two["cpu_ms_per_step"])),
                 "settings": setting + "; total of 2 spawned processes started together (barrier), overlapping "
                             "windows, OMP/OpenBLAS/MKL threads 1 each"})
    return rows


def bench_raycast(min_s: float = 3.0, batch: int = 64) -> list[dict]:
    """``sim.renderer=raycast`` against PyBullet's getCameraImage in the same process: 416x128 depth
    frames/s at batch 1 and ``batch`` (one call, ``batch`` scenes and poses), and the obstacle env's
    and the quadrotor's quad_obstacle env's steps/s with a depth observation under either renderer; the
    drone camera's 128x96 frames/s in the forest and the corridor (``_quad_camera_rows``). Scenes: the closed-loop task's (density 10);
    poses near the start, heading +-0.5 rad, roll and pitch ~0.02 rad (what the task's vehicle shows)."""
    import pybullet as p

    from uwrl.sim.camera import Camera, CameraConfig
    from uwrl.sim.frames import euler_to_quat
    from uwrl.sim.raycast import RaycastGeometry, RaycastRenderer
    from uwrl.sim.scenes import SceneConfig, build_in_pybullet, generate_scene
    from uwrl.splits import split_seed

    cfg = SceneConfig(density=10.0)
    rng = np.random.default_rng(0)
    scenes = [generate_scene(cfg, split_seed("train", i)) for i in range(batch)]
    geoms = [RaycastGeometry.from_scene(sc) for sc in scenes]
    pos = np.column_stack([rng.uniform(-1, 1, batch), rng.uniform(-1, 1, batch), np.full(batch, cfg.band_center)])
    quat = euler_to_quat(np.column_stack([rng.normal(0, 0.02, batch), rng.normal(0, 0.02, batch),
                                          rng.uniform(-0.5, 0.5, batch)]))
    cam = Camera(CameraConfig(width=416, height=128, segmentation=False))
    client = p.connect(p.DIRECT)
    try:
        build_in_pybullet(scenes[0], client)
        k = [0]

        def bullet():
            k[0] = (k[0] + 1) % batch
            cam.raw_image(client, pos[k[0]], quat[k[0]])
        bare = _rate(bullet, 1, min_s)
    finally:
        p.disconnect(client)
    rates = {}
    for backend in ("numba", "numpy"):   # the compiled kernel (default) and the NumPy reference
        rr = RaycastRenderer(cam, backend=backend)
        o1, o64 = rr.render(geoms[:1], pos[:1], quat[:1]), rr.render(geoms, pos, quat)   # compiled, output arrays
        rates[backend] = (_rate(lambda: rr.render(geoms[:1], pos[:1], quat[:1], out=o1), 1, min_s),
                          _rate(lambda: rr.render(geoms, pos, quat, out=o64), batch, min_s))
    setting = "416x128, hfov 80 deg, closed-loop task scenes (density 10), 1 process"
    rows = [{"bench": "bare getCameraImage 416x128 (raycast reference)", "frames_per_s": bare,
             "settings": setting + "; PyBullet TinyRenderer, no segmentation mask, scene 0 at the raycast rows' poses"},
            *({"bench": f"raycast depth+range+ids 416x128, batch {n}{'' if backend == 'numba' else ', numpy'}",
               "frames_per_s": rates[backend][i], "ratio_to_bare_render": rates[backend][i] / bare,
               "settings": setting + f"; backend {backend}, {n} scene(s) and pose(s) per call into the previous "
                                     f"call's output arrays, one thread"}
              for backend in ("numba", "numpy") for i, n in enumerate((1, batch)))]
    rows += _raycast_torch_rows(cam, geoms, pos, quat, bare, setting, min_s)
    env_rates = {}
    for renderer in ("pybullet", "raycast"):
        core = _obstacle_core(416, 128, observation="depth", extra=("sim.scene.density=10.0", f"sim.renderer={renderer}"))
        env_rates[renderer] = _rate(_obstacle_stepper(core, rng), 1, min_s)
        core.close()
        rows.append({"bench": f"obstacle env, depth 416x128, renderer={renderer}", "steps_per_s": env_rates[renderer],
                     **({"ratio_to_bare_render": env_rates[renderer] / env_rates["pybullet"]} if renderer == "raycast" else {}),
                     "settings": "BlueROV2 Heavy, physics 240 Hz / control 20 Hz, random discrete actions, density 10, "
                                 "resets included; the raycast ratio is to the env with renderer=pybullet"})
    rows += _quad_camera_rows(rng, min_s)
    quad = {}
    for renderer in ("pybullet", "raycast"):
        core = bench_core(["sim=quadrotor", "task=quad_obstacle", f"sim.renderer={renderer}"])
        core.reset()
        quad[renderer] = _quad_obstacle_rates(core, rng, min_s)
        d = core.describe()
        core.close()
        rows.append({"bench": f"quad_obstacle env, depth 64x48, renderer={renderer}", **quad[renderer],
                     **({"ratio_to_bare_render": quad[renderer]["steps_per_s"] / quad["pybullet"]["steps_per_s"]}
                        if renderer == "raycast" else {}),
                     "settings": f"{d['airframe']}, physics {d['physics_hz']:g} Hz / control {d['control_hz']:g} Hz, "
                                 f"policy {1 / d['policy_period_s']:g} Hz, camera {d['camera']} min-pooled to 64x48, "
                                 f"textured {d['scene']['kind']} {d['scene']['length']:g} x {d['scene']['width']:g} m, "
                                 f"forward 1-1.5 m/s weaving +-0.3 rad/s, 1 drone; resets (a new forest each) timed "
                                 f"apart; the raycast ratio is to the env with renderer=pybullet"})
    return rows


def _quad_camera_rows(rng, min_s: float, n: int = 32) -> list[dict]:
    """The drone camera's 128x96 depth frames/s in scene 0 of the forest and of the corridor: bare
    getCameraImage and raycast (numba, batch 1, into the previous call's arrays) at the same n poses,
    1.5 m up, heading +-0.5 rad, roll and pitch ~0.1 rad, the camera >= 0.3 m from every footprint."""
    import pybullet as p

    from uwrl.sim.camera import Camera
    from uwrl.sim.frames import euler_to_quat
    from uwrl.sim.quad_scenes import QuadSceneConfig, build_quad_scene, generate_quad_scene
    from uwrl.sim.quadrotor import QuadrotorConfig, camera_config
    from uwrl.sim.raycast import RaycastGeometry, RaycastRenderer

    cam = Camera(camera_config(QuadrotorConfig()))
    rows = []
    for kind in ("forest", "indoor"):
        scene = generate_quad_scene(QuadSceneConfig(kind=kind), 0)
        fp, cfg = scene.footprints(), scene.config
        poses = []
        while len(poses) < n:
            pos = np.array([rng.uniform(0.0, cfg.length), rng.uniform(-0.4, 0.4) * cfg.width, -1.5])
            c = cam.pose(pos, euler_to_quat(np.zeros(3)))[0]
            circ = fp["circles"]
            lo, hi = fp["rectangles"].min(1) - 0.3, fp["rectangles"].max(1) + 0.3     # axis-aligned in these scenes
            if (np.hypot(circ[:, 0] - c[0], circ[:, 1] - c[1]) > circ[:, 2] + 0.3).all() and \
                    not ((lo <= c[:2]) & (c[:2] <= hi)).all(1).any():
                poses.append((pos, euler_to_quat(np.array([rng.normal(0, 0.1), rng.normal(0, 0.1), rng.uniform(-0.5, 0.5)]))))
        client = p.connect(p.DIRECT)
        try:
            geom = RaycastGeometry.from_quad_scene(scene, build_quad_scene(scene, client))
            k = [0]

            def bullet():
                k[0] = (k[0] + 1) % n
                cam.raw_image(client, *poses[k[0]])
            bare = _rate(bullet, 1, min_s)
        finally:
            p.disconnect(client)
        rr = RaycastRenderer(cam, backend="numba")
        out = rr.render_one(geom, *poses[0])
        out = {key: v[None] for key, v in out.items()}

        def ray():
            k[0] = (k[0] + 1) % n
            pos, q = poses[k[0]]
            rr.render([geom], pos[None], q[None], out=out)
        fps = _rate(ray, 1, min_s)
        setting = f"{cam.width}x{cam.height}, hfov {cam.cfg.hfov_deg:g} deg, far {cam.far:g} m, textured {kind} scene 0, 1 process"
        rows += [{"bench": f"bare getCameraImage {cam.width}x{cam.height}, quad {kind}", "frames_per_s": bare,
                  "settings": setting + "; PyBullet TinyRenderer with segmentation, the raycast row's poses"},
                 {"bench": f"raycast depth+range+ids {cam.width}x{cam.height}, quad {kind}", "frames_per_s": fps,
                  "ratio_to_bare_render": fps / bare, "settings": setting + "; backend numba, batch 1, one thread"}]
    return rows


def _quad_obstacle_rates(core, rng, min_s: float) -> dict:
    """quad_obstacle steps/s of one drone flying north with some weave (a0 in [0, 0.5]: 1-1.5 m/s, yaw
    rate +-0.3 rad/s), without and with the episode resets."""
    def step() -> float:
        a = np.column_stack([rng.uniform(0.0, 0.5, core.n), np.zeros(core.n), rng.uniform(-0.2, 0.2, core.n)])
        _, _, term, trunc, _ = core.step(a)
        done = term | trunc
        if not done.any():
            return 0.0
        t0 = time.perf_counter()
        core.reset(done)
        return time.perf_counter() - t0

    step()
    n, resets, t_reset, t0 = 0, 0, 0.0, time.perf_counter()
    while time.perf_counter() - t0 < min_s or n < 5:
        dt = step()
        t_reset += dt
        resets += dt > 0
        n += 1
    elapsed = time.perf_counter() - t0
    return {"steps_per_s": n / (elapsed - t_reset), "steps_per_s_with_resets": n / elapsed,
            "episode_resets": int(resets), "steps": n}


# The shared DQN settings of the training comparison (SB3 names in comments).
TRAIN = dict(frames=6000, learning_starts=1000, batch_size=32, buffer_size=10_000, lr=1e-4,
             updates_per_frame=0.25,          # train_freq=4, gradient_steps=1
             target_update_every=1000,        # gradient steps; SB3 target_update_interval=4000 env steps
             gamma=0.99, max_grad_norm=10.0)


def bench_sb3() -> dict:
    import gymnasium as gym
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback

    import uwrl  # noqa: F401

    job_threads(0, who="bench")
    p = TRAIN
    env = gym.make("uwrl/ArmReach-v0", variant="A")

    class Clock(BaseCallback):
        t_learn = None

        def _on_step(self):
            if self.num_timesteps == p["learning_starts"]:
                self.t_learn = time.perf_counter()
            return True

    clock = Clock()
    model = DQN("CnnPolicy", env, learning_rate=p["lr"], buffer_size=p["buffer_size"],
                learning_starts=p["learning_starts"], batch_size=p["batch_size"], gamma=p["gamma"],
                train_freq=4, gradient_steps=1, target_update_interval=int(p["target_update_every"] / p["updates_per_frame"]),
                max_grad_norm=p["max_grad_norm"], exploration_fraction=0.5, seed=0, verbose=0, device="cpu")
    model.learn(p["frames"], callback=clock)
    fps = (p["frames"] - p["learning_starts"]) / (time.perf_counter() - clock.t_learn)
    return {"bench": "DQN training, Stable-Baselines3 2.9 (CnnPolicy)", "frames_per_s": fps,
            "settings": "1 env, fp32, Nature CNN + 512 FC, batch 32, buffer 10k, train_freq 4, target every 4000 steps"}


def bench_uwrl(num_envs: int, fast: bool) -> dict:
    from uwrl.config import compose_config

    from uwrl.train.runner import run_experiment

    p = TRAIN
    over = ["exp=arm_dqn_a", "algo.eps_frames=20000", "task.reward=sign", "task.success_bonus=0", f"trainer.total_frames={p['frames']}", f"trainer.num_envs={num_envs}",
            f"trainer.frames_per_batch={max(32, num_envs)}", f"algo.learning_starts={p['learning_starts']}",
            f"algo.batch_size={p['batch_size']}", f"algo.buffer_size={p['buffer_size']}", f"algo.lr={p['lr']}",
            f"algo.updates_per_frame={p['updates_per_frame']}", f"algo.target_update_every={p['target_update_every']}",
            "algo.target_update=hard", "algo.double=false", "algo.dueling=false", "algo.loss=smooth_l1",
            f"algo.bf16={fast}", f"algo.channels_last={fast}", "trainer.eval_every_frames=1000000",
            "trainer.final_eval_episodes=1", "trainer.checkpoint_every_frames=1000000", "trainer.save_buffer=false",
            "logger.record=false", "logger.progress=false", "threads=0"]
    cfg = compose_config(over)
    with tempfile.TemporaryDirectory() as d:
        run_experiment(cfg, Path(d), multirun=False)
        hist = json.loads((Path(d) / "history.json").read_text())
    rows = [r for r in hist if "train/fps" in r and r["frames"] > p["learning_starts"] + 200]
    fps = (rows[-1]["frames"] - rows[0]["frames"]) / (rows[-1]["wall_s"] - rows[0]["wall_s"])   # total/total, as for SB3
    return {"bench": f"DQN training, uwrl ({num_envs} env{'s' if num_envs > 1 else ''}, "
                     f"{'bf16 + channels-last' if fast else 'fp32'})", "frames_per_s": fps,
            "settings": f"TorchRL Collector + DQNLoss, same network/batch/buffer/target/updates per frame; {num_envs} envs"}


CLOSED_LOOP = (("d3qn_simdepth", "sim depth -> CtrlNet"), ("d3qn_monodepth", "RGB -> GeoNet -> CtrlNet"),
               ("d3qn_rgb", "RGB -> CtrlNet"), ("transmission_escape", "RGB -> transmission CNN -> escape -> P"),
               ("obstacle_straight", "straight ahead (render + control only)"))


def closed_loop_rate(cfg, min_s: float) -> dict:
    """One vehicle (batch 1) of ``cfg``'s experiment in closed loop for ``min_s`` s: the policy's greedy
    decision, then the core's step (physics, render, perception in the observation path).
    ``steps_per_s`` leaves out the episode resets (each builds a new scene), ``steps_per_s_with_resets``
    counts them in; ``camera`` is the core's description of its camera."""
    import torch

    from uwrl.build import make_algo, make_core, make_env

    torch.manual_seed(0)
    algo = make_algo(cfg, make_env(cfg, 1, seed=0))
    core = make_core(cfg, 1, seed=0)
    obs = core.reset()
    discrete = hasattr(core.action_space, "n")
    resets, t_reset = 0, 0.0

    def step():
        nonlocal obs, resets, t_reset
        a = algo.act_greedy({k: torch.as_tensor(v) for k, v in obs.items()})[0].numpy()
        o, _, term, trunc, _ = core.step(a.astype(np.int64) if discrete else a)
        if (term | trunc).any():   # a new scene is built: not part of a control step
            t0 = time.perf_counter()
            o = core.reset()
            t_reset += time.perf_counter() - t0
            resets += 1
        obs = o

    step()   # warm-up here, so that a reset in it is not counted below
    resets, t_reset = 0, 0.0    # what step() counts from here on
    n, elapsed = _timed(step, min_s, warm_up=False)
    camera = core.describe()["camera"]
    core.close()
    return {"steps_per_s": n / (elapsed - t_reset), "steps_per_s_with_resets": n / elapsed,
            "episode_resets": resets, "steps": n, "camera": camera}


def bench_closed_loop(min_s: float = 5.0, fast_variants: bool = True) -> list[dict]:
    """Closed-loop control rate of one vehicle (batch 1) per pipeline on the whole machine: camera
    render, perception (the latest trained checkpoint, or seed-0 weights of the same architecture
    when none is trained: the rate does not depend on the weights), the policy's decision and the
    step. The GeoNet pipeline also with bfloat16 autocast + channels-last perception. ``steps_per_s``
    is the control rate (episode resets, which build a new scene, timed apart);
    ``steps_per_s_with_resets`` counts them in."""

    import torch
    from uwrl.config import compose_config

    from uwrl.perception.checkpoint import latest_checkpoint, save_checkpoint
    from uwrl.perception.models import MODELS

    job_threads(0, who="bench")                  # the idle cores (the whole machine when idle)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for exp, pipeline in CLOSED_LOOP:
            cfg = compose_config([f"exp={exp}"])
            name = cfg.perception.name
            variants = [("fp32", [])] + ([("bf16 + channels-last", ["perception.observe.bf16=true",
                                                                     "perception.observe.channels_last=true"])]
                                         if name != "none" and fast_variants else [])
            ck, trained = None, True
            if name != "none":
                ck = latest_checkpoint(name)
                if ck is None:
                    cls, trained = MODELS[name], False
                    fields = set(cls.settings_cls.__dataclass_fields__)
                    st = cls.settings_cls(**({"height": 128, "width": 416} if "height" in fields else {}))
                    ck = save_checkpoint(f"{tmp}/{name}.pt", cls(st), **({"scale_factor": 1.0} if cls.monocular else {}))
            for label, extra in variants:
                cfg = compose_config([f"exp={exp}", *extra]
                                  + ([f"perception.checkpoint={ck}"] if ck else []))
                r = closed_loop_rate(cfg, min_s)
                camera = r.pop("camera")
                if name != "none" and cfg.perception.observe.bf16 and not extra:
                    label = "bf16 + channels-last" if cfg.perception.observe.channels_last else "bf16"
                rows.append({"bench": f"closed loop {exp} ({label})", **r, "pipeline": pipeline,
                             "perception_checkpoint": str(ck) if trained else "untrained weights (speed only)",
                             "settings": f"1 vehicle, {camera}, control {cfg.sim.control_hz} Hz "
                                         f"in sim time; torch threads {torch.get_num_threads()}"})
    return rows
