"""``make bench ARGS=--quad-only``: the quadrotor rows (issue 16 §8).

* env steps/s of one drone (a ``QuadFlightBatch`` of one env, as training and evaluation step it) in
  the textured forest: no camera; ``quad_waypoint`` 128x96 RGB + depth; ``quad_obstacle`` 64x48 depth
  (the 128x96 render min-pooled); each camera row against the bare ``getCameraImage`` of the same
  size, renderer, flags, light, projection, scene and client, interleaved with the env's steps at
  the pose the env has just rendered (``uwrl.bench.suites._camera_rates``, as the underwater rows).
  A waypoint step flies 12 control steps (48 Hz control, 4 Hz policy) before its render, so it is
  also timed at ``task.policy_hz=48``: one render per control step, the underwater rows' measure;
* 1 and 2 such envs in parallel spawned processes (128x96 RGB + depth);
* the batched NumPy model + controller at 1/16/256/1024 drones (``uwrl.reports.quad_step.bench``);
* closed-loop rate of one drone per pipeline (``uwrl.bench.suites.closed_loop_rate``) and the
  RGB -> depth net -> WPNet inference rate at batch 1, fp32 and bf16 autocast. Networks without a
  trained checkpoint run on seed-0 weights of the same architecture at the quadrotor camera's size
  (the rate does not depend on the weights).

Episode resets (each builds a new forest) are timed apart and left out of the step rates."""
from __future__ import annotations

import tempfile
import time

import numpy as np

from uwrl.bench.suites import _camera_rates, _parallel_rate, _threads, _timed, bench_core, closed_loop_rate

SCENE = ("+sim.scene.texture=true",)       # the closed-loop task's textured forest (conf/shared/quad_forest_closed_loop.yaml)
# (experiment, pipeline, needs a depth net, needs a WPNet)
CLOSED_LOOP = (("quad_straight", "waypoint 1.5 m ahead (render + control only)", False, False),
               ("quad_expert", "scene map + true pose -> wavefront -> waypoint", False, False),
               ("quad_waypoint_gtdepth", "RGB + sim depth -> WPNet (RGB-D) -> controller", False, True),
               ("quad_waypoint", "RGB -> depth net -> WPNet (RGB-D) -> controller", True, True))


def _quad_core(task: str, extra: tuple[str, ...] = (), seed: int = 0):
    core = bench_core(["sim=quadrotor", f"task={task}", *SCENE, *extra], seed=seed)
    core.reset()
    return core


def _action(core, rng) -> np.ndarray:
    """A drone flying north with some weave: a waypoint 1.5 m ahead (±0.5 m right, ±0.1 m down,
    identity quaternion) or a velocity command (forward 0.5-1 of its range, yaw rate ±0.3)."""
    if core.waypoint_mode:
        return np.column_stack([np.full(core.n, 1.5), rng.uniform(-0.5, 0.5, core.n), rng.uniform(-0.1, 0.1, core.n),
                                np.zeros((core.n, 3)), np.ones(core.n)]).astype(np.float32)
    return np.column_stack([rng.uniform(0.0, 0.5, core.n), np.zeros(core.n),
                            rng.uniform(-0.2, 0.2, core.n)]).astype(np.float32)


def _stepper(core, rng):
    """step() -> seconds spent in resets during it (left out of the rates)."""
    def step() -> float:
        _, _, term, trunc, _ = core.step(_action(core, rng))
        done = term | trunc
        if not done.any():
            return 0.0
        t0 = time.perf_counter()
        core.reset(done)
        return time.perf_counter() - t0
    return step


def _env_rate(core, rng, min_s: float) -> tuple[float, int]:
    step = _stepper(core, rng)
    step()
    n, t_reset, t0 = 0, 0.0, time.perf_counter()
    while time.perf_counter() - t0 < min_s or n < 5:
        t_reset += step()
        n += 1
    return n / (time.perf_counter() - t0 - t_reset), n


def _describe(core) -> str:
    d = core.describe()
    return (f"{d['airframe']}, physics {d['physics_hz']:g} Hz / control {d['control_hz']:g} Hz, policy "
            f"{1 / d['policy_period_s']:g} Hz ({core.control_steps} control steps a step), camera {d['camera']}, "
            f"{'textured ' if d['scene'].get('texture') else ''}{d['scene']['kind']} {d['scene']['length']:g} x {d['scene']['width']:g} m, 1 drone, "
            f"resets timed apart")


def bench_quad_env(min_s: float = 3.0) -> list[dict]:
    rng = np.random.default_rng(0)
    rows = []
    core = _quad_core("quad_waypoint")
    setting = _describe(core)
    core._render = lambda i: None          # physics, controller, contacts, clearance, observation only
    rate, n = _env_rate(core, rng, min_s)
    rows.append({"bench": "quad env, no camera", "steps_per_s": rate, "steps": n,
                 "settings": setting + "; no render"})
    core.close()
    for task, extra, what in (("quad_waypoint", (), "128x96 RGB + depth"),
                              ("quad_waypoint", ("task.policy_hz=48",), "128x96 RGB + depth, policy 48 Hz"),
                              ("quad_obstacle", (), "64x48 depth (128x96 min-pooled)")):
        core = _quad_core(task, extra)
        fps, bare, n = _camera_rates(core, rng, min_s, _stepper(core, rng))
        setting = _describe(core)
        rows.append({"bench": f"bare getCameraImage {core.camera.width}x{core.camera.height}",
                     "steps_per_s": bare,
                     "settings": "PyBullet TinyRenderer, same scene, client and poses as the env row below "
                                 "(interleaved with its steps)"})
        rows.append({"bench": f"{task} env, {what}", "steps_per_s": fps, "ratio_to_bare_render": fps / bare,
                     "steps": n, "settings": setting})
        core.close()
    return rows


def _worker(args):
    """One spawned process: a quad_waypoint env (128x96 RGB + depth) stepped for ``min_s`` s after a
    shared start."""
    barrier, min_s, seed = args
    rng = np.random.default_rng(seed)
    core = _quad_core("quad_waypoint", seed=seed)
    step = _stepper(core, rng)
    for _ in range(3):
        step()
    barrier.wait()
    n, t_reset, t0, c0 = 0, 0.0, time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < min_s:
        t_reset += step()
        n += 1
    wall = time.perf_counter() - t0
    return n, wall - t_reset, t0, _threads(), (time.process_time() - c0) / n


def bench_quad_parallel(min_s: float = 4.0) -> list[dict]:
    one, two = _parallel_rate(1, min_s, _worker), _parallel_rate(2, min_s, _worker)
    setting = "quad_waypoint, 128x96 RGB + depth, textured forest; spawned processes, OMP/OpenBLAS/MKL threads 1"
    return [{"bench": "quad env, 1 process", **one, "settings": setting},
            {"bench": "quad env, 2 processes", **two, "scaling_to_1": two["steps_per_s"] / one["steps_per_s"],
             "scaling_from_cpu_time": 2 * one["cpu_ms_per_step"][0] / float(np.mean(two["cpu_ms_per_step"])),
             "settings": setting + "; total of 2 started together (barrier)"}]


def bench_quad_model(seconds: float = 2.0) -> list[dict]:
    from uwrl.reports.quad_step import bench

    rates = bench(seconds=seconds)
    return [{"bench": "quad model + controller, batched", "arms": n, "frames_per_s": v, "ratio_to_one_by_one": v / rates[1],
             "settings": "cf2x, NumPy, a drone-step = one 240 Hz physics step, the controller every 5th; "
                         "1 process, ratio to 1 drone"} for n, v in rates.items()]


# the experiments that train the loop's two networks: their perception model names them
DEPTH_EXP, WPNET_EXP = "quad_depth", "quad_wpnet_rgbd"


def _model_names() -> tuple[str, str]:
    from uwrl.config import compose_config

    return tuple(compose_config([f"exp={e}"]).perception.name for e in (DEPTH_EXP, WPNET_EXP))


def _untrained(tmp: str) -> tuple[str, str]:
    """Seed-0 depth net and WPNet checkpoints at the quadrotor camera's 128x96 (rates only)."""
    import torch

    from uwrl.perception.checkpoint import save_checkpoint
    from uwrl.perception.models import MODELS

    torch.manual_seed(0)
    depth_name, wpnet_name = _model_names()
    depth = MODELS[depth_name]
    d = save_checkpoint(f"{tmp}/{depth_name}.pt", depth(depth.settings_cls(height=96, width=128, max_depth=20.0)),
                       scale_factor=1.0)
    wp = MODELS[wpnet_name]
    w = save_checkpoint(f"{tmp}/{wpnet_name}.pt", wp(wp.settings_cls(height=96, width=128)))
    return str(d), str(w)


def _checkpoints(tmp: str) -> dict:
    """{"depth": (path, trained), "waypoints": (path, trained)}: the newest trained ones, else seed-0 weights."""
    from uwrl.perception.checkpoint import latest_checkpoint

    d0, w0 = _untrained(tmp)
    depth_name, wpnet_name = _model_names()
    d = latest_checkpoint(depth_name, experiment=DEPTH_EXP)
    w = latest_checkpoint(wpnet_name, experiment=WPNET_EXP)
    return {"depth": (str(d), True) if d else (d0, False), "waypoints": (str(w), True) if w else (w0, False)}


def bench_quad_closed_loop(min_s: float = 5.0) -> list[dict]:
    import torch

    from uwrl.config import compose_config
    from uwrl.threads import job_threads

    job_threads(0, who="bench")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        ck = _checkpoints(tmp)
        for exp, pipeline, depth, wpnet in CLOSED_LOOP:
            over = ([f"perception.checkpoint={ck['depth'][0]}"] if depth else []) + \
                   ([f"algo.checkpoint={ck['waypoints'][0]}"] if wpnet else [])
            r = closed_loop_rate(compose_config([f"exp={exp}", *over]), min_s)
            used = [f"{k} {'trained: ' + ck[k][0] if ck[k][1] else 'untrained weights (speed only)'}"
                    for k, on in (("depth", depth), ("waypoints", wpnet)) if on]
            rows.append({"bench": f"closed loop {exp}", **{k: v for k, v in r.items() if k != "camera"},
                         "pipeline": pipeline, "networks": "; ".join(used) or "none",
                         "settings": f"1 drone, {r['camera']}, policy 4 Hz in sim time; torch threads "
                                     f"{torch.get_num_threads()}"})
        rows += _inference(ck, min_s / 2)
    return rows


def _inference(ck: dict, min_s: float) -> list[dict]:
    """RGB -> depth net -> WPNet (RGB-D) at batch 1 on a 128x96 frame: the perception and policy of the
    seed's loop without the simulator, fp32 and bf16 autocast."""
    import torch

    from contextlib import nullcontext

    from uwrl.perception.checkpoint import load_checkpoint, model_from_checkpoint
    from uwrl.perception.observe import PerceptionObserver

    depth_name, wpnet_name = _model_names()
    depth = model_from_checkpoint(load_checkpoint(ck["depth"][0], expect=depth_name))
    wpnet = model_from_checkpoint(load_checkpoint(ck["waypoints"][0], expect=wpnet_name)).eval()
    rgb = torch.randint(0, 256, (1, 3, 96, 128), dtype=torch.uint8)
    rows = []
    for label, bf16 in (("fp32", False), ("bf16 autocast", True)):
        observer = PerceptionObserver(depth, bf16=bf16, max_depth=wpnet.settings.max_depth)   # as in the loop's obs path

        def run():
            d = observer.predict(rgb)
            with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16) if bf16 else nullcontext():
                wpnet(wpnet.assemble(rgb.float() / 255.0, d))

        n, s = _timed(run, min_s)
        rows.append({"bench": f"RGB -> depth net -> WPNet inference ({label})", "steps_per_s": n / s,
                     "settings": f"batch 1, 128x96, torch threads {torch.get_num_threads()}; "
                                 f"depth net {'trained' if ck['depth'][1] else 'untrained'}, "
                                 f"WPNet {'trained' if ck['waypoints'][1] else 'untrained'} (rate only)"})
    return rows


def bench_quad(min_s: float = 3.0) -> list[dict]:
    """Every quadrotor row; ``min_s`` s of timing per row (the batched model 2/3 of it per size)."""
    return (bench_quad_env(min_s) + bench_quad_parallel(1.3 * min_s) + bench_quad_model(2 * min_s / 3)
            + bench_quad_closed_loop(1.6 * min_s))
