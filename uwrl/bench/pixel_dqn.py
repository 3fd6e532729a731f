"""``make bench ARGS=--pixel-dqn-only``: the pixel DQN learner of ``arm_dqn_a`` (Nature CNN,
dueling, double, batch 32 of 84x84x4 uint8 arm frames) under each numeric variant: fp32 or
bfloat16 autocast, channels-last on or off, and ``torch.compile`` of the loss module on the
fastest of them (a row saying why when it does not compile here); cuda rows when torch sees a GPU.

Per variant: learner updates/s (``algo.update()``: a replay sample, the loss, backward, Adam,
the target step) and the batched arm env's frames/s through the training path (TorchRL's
collector over ``trainer.num_envs`` arms acting with the variant's network, each batch into the
replay) at ``algo.updates_per_frame`` updates per frame, and without updates (collection alone).
The replay is first filled with frames of the env itself.

What bounds it: each row also gives the update's floating-point work (counted by torch's
FlopCounterMode on the Q network: the forward and backward pass of the batch, plus the forwards of
the next frames through the online and the target network for the double-DQN target), the
GFLOP/s that makes at the measured updates/s, and that as a fraction of the same device's fp32
matmul throughput measured in the same run (a 1024x1024 product on the same threads); a
``right-sized encoder`` row runs the same learner with ``arm_dqn_plus_a``'s ``arm_cnn_s4``."""
from __future__ import annotations

import time

import torch

VARIANTS = (("fp32", False, False), ("fp32 + channels-last", False, True), ("bf16", True, False),
            ("bf16 + channels-last", True, True),
            ("fp32, right-sized encoder (arm_cnn_s4)", False, False, ("algo.network=arm_cnn_s4",)))
MATMUL = 1024                        # the matmul probe's size
EXCLUDE = ("action_value", "chosen_action_value", "collector", "pose", ("next", "pose"))   # as the trainer's observe


def _learner(bf16: bool, channels_last: bool, device: str, fill: int, threads: int, overrides=()):
    from uwrl.build import make_algo, make_env
    from uwrl.config import compose_config

    cfg = compose_config(["exp=arm_dqn_a", f"algo.bf16={bf16}", f"algo.channels_last={channels_last}",
                          "algo.buffer_size=10000", f"device={device}", f"threads={threads}", *overrides])
    torch.manual_seed(0)
    env = make_env(cfg, cfg.trainer.num_envs, seed=0)
    algo = make_algo(cfg, env)
    n = cfg.trainer.num_envs
    batch = env.rollout(max(1, fill // n), policy=algo.policy, break_when_any_done=False, auto_cast_to_device=True)
    algo.observe(batch.exclude(*[k for k in EXCLUDE if k in batch.keys(True)]))
    return cfg, env, algo


def _updates_per_s(algo, min_s: float) -> float:
    for _ in range(3):                      # warm-up (and, compiled, the compilation)
        algo.update()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < min_s or n < 5:
        algo.update()
        n += 1
    return n / (time.perf_counter() - t0)


def update_gflop(algo, obs_shape: tuple[int, ...], batch: int, double: bool) -> float:
    """GFLOP of one update's network passes (the module docstring says which), counted by torch."""
    from torch.utils.flop_counter import FlopCounterMode

    x = torch.zeros((batch, *obs_shape), dtype=torch.uint8, device=algo.device)
    with FlopCounterMode(display=False) as train:
        algo.qnet(x).sum().backward()
    algo.qnet.zero_grad(set_to_none=True)
    with FlopCounterMode(display=False) as forward, torch.no_grad():
        algo.qnet(x)
    return (train.get_total_flops() + (2 if double else 1) * forward.get_total_flops()) / 1e9


def matmul_gflops(device: str, min_s: float) -> float:
    """fp32 GFLOP/s of a MATMUL x MATMUL product on ``device`` with the current torch threads."""
    a = torch.randn(MATMUL, MATMUL, device=device)
    b = torch.randn(MATMUL, MATMUL, device=device)
    sync = torch.cuda.synchronize if device == "cuda" else (lambda: None)
    for _ in range(3):
        a @ b
    sync()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < min_s or n < 5:
        a @ b
        n += 1
    sync()
    return 2 * MATMUL**3 * n / (time.perf_counter() - t0) / 1e9


def _frames_per_s(cfg, env, algo, updates_per_frame: float, min_s: float) -> float:
    """Frames/s of the training path: collector batches into the replay, ``updates_per_frame``
    gradient steps per frame (0: collection alone)."""
    from uwrl.train.collectors import make_collector

    collector = make_collector(cfg, env, algo.policy, 10**9, 0, **getattr(algo, "collector_kwargs", {}))
    debt, frames, t0, warm = 0.0, 0, None, 1
    try:
        for batch in collector:
            algo.observe(batch.exclude(*[k for k in EXCLUDE if k in batch.keys(True)]))
            debt += batch.numel() * updates_per_frame
            while debt >= 1:
                algo.update()
                debt -= 1
            if warm:                        # the first batch: start-up, not the rate
                warm -= 1
                if not warm:
                    t0 = time.perf_counter()
                continue
            frames += batch.numel()
            if time.perf_counter() - t0 >= min_s and frames >= 3 * batch.numel():
                break
    finally:
        collector.shutdown()
    return frames / (time.perf_counter() - t0)


def bench_pixel_dqn(min_s: float = 3.0, fill: int = 2048, compile_variant: bool = True, threads: int = 0,
                    variants=VARIANTS) -> list[dict]:
    """The rows of the module docstring; ``threads`` torch threads (0: the idle cores). The
    torch.compile row compiles the fastest eager variant of the device."""
    from uwrl.threads import job_threads

    threads = job_threads(threads, who="bench")
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    rows = []
    for device in devices:
        matmul = {"bench": f"fp32 matmul {MATMUL}x{MATMUL}, {device}", "device": device,
                  "gflops": matmul_gflops(device, min_s),
                  "settings": f"torch threads {torch.get_num_threads()}; the learner rows' matmul column divides by it"}
        rows.append(matmul)
        eager = [_row(device, *v, compiled=False, min_s=min_s, fill=fill, threads=threads) for v in variants]
        base = eager[0]["updates_per_s"]
        for r in eager:
            r["ratio_to_fp32"] = r["updates_per_s"] / base
        if compile_variant and device == "cpu":
            best = max((r for r in eager if not r["overrides"]), key=lambda r: r["updates_per_s"])
            r = _row(device, *next(v for v in variants if v[0] == best["variant"]), compiled=True, min_s=min_s,
                     fill=fill, threads=threads)
            if "updates_per_s" in r:
                r["ratio_to_fp32"] = r["updates_per_s"] / base
                r["ratio_to_eager"] = r["updates_per_s"] / best["updates_per_s"]
            eager.append(r)
        for r in eager:
            if "updates_per_s" in r:
                r["learner_gflops"] = r["gflop_per_update"] * r["updates_per_s"]
                r["fraction_of_matmul"] = r["learner_gflops"] / matmul["gflops"]
                # the learner alone, at the experiment's updates per frame, allows at most this many frames/s
                r["frames_per_s_learner_bound"] = r["updates_per_s"] / r["updates_per_frame"]
        rows += eager
    return rows


def _row(device: str, label: str, bf16: bool, cl: bool, overrides=(), *, compiled: bool, min_s: float, fill: int,
         threads: int) -> dict:
    cfg, env, algo = _learner(bf16, cl, device, fill, threads, overrides)
    A = cfg.algo
    row = {"bench": f"pixel DQN learner, {device}, {label}" + (", torch.compile" if compiled else ""), "device": device,
           "variant": label, "compiled": compiled, "overrides": " ".join(overrides),
           "settings": f"arm_dqn_a: {A.network}, dueling {A.dueling}, double {A.double}, batch {A.batch_size}, "
                       f"84x84x4 uint8, {cfg.trainer.num_envs} arms, collector batches of "
                       f"{cfg.trainer.frames_per_batch}, torch threads {torch.get_num_threads()}"}
    try:
        if compiled:
            try:
                t0 = time.perf_counter()
                algo.loss = torch.compile(algo.loss)     # update() calls it; the target step keeps the module
                algo.update()
                row["compile_s"] = round(time.perf_counter() - t0, 1)
            except Exception as e:  # noqa: BLE001  (any backend or tracing failure: the row says why)
                first = str(e).strip().splitlines()[0][:160] if str(e).strip() else ""
                row["skipped"] = f"torch.compile failed: {type(e).__name__}" + (f": {first}" if first else "")
                return row
        row["gflop_per_update"] = update_gflop(algo, tuple(env.observation_spec[algo.obs_key].shape[-3:]),
                                               A.batch_size, A.double)
        row["updates_per_s"] = _updates_per_s(algo, min_s)
        row["updates_per_frame"] = A.updates_per_frame
        row["frames_per_s"] = _frames_per_s(cfg, env, algo, A.updates_per_frame, min_s)
        row["collect_frames_per_s"] = _frames_per_s(cfg, env, algo, 0.0, min_s)
        return row
    finally:
        env.close()
