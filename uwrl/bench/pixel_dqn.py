"""``make bench ARGS=--pixel-dqn-only``: the pixel DQN learner of ``arm_dqn_a`` (Nature CNN,
dueling, double, batch 32 of 84x84x4 uint8 arm frames) under each numeric variant: fp32 or
bfloat16 autocast, channels-last on or off, and ``torch.compile`` of the loss module on the
fastest of them (a row saying why when it does not compile here); cuda rows when torch sees a GPU.

Per variant: learner updates/s (``algo.update()``: a replay sample, the loss, backward, Adam,
the target step) and the batched arm env's frames/s through the training path (TorchRL's
collector over ``trainer.num_envs`` arms acting with the variant's network, each batch into the
replay) at ``algo.updates_per_frame`` updates per frame, and without updates (collection alone).
The replay is first filled with frames of the env itself."""
from __future__ import annotations

import time

import torch

VARIANTS = (("fp32", False, False), ("fp32 + channels-last", False, True), ("bf16", True, False),
            ("bf16 + channels-last", True, True))
EXCLUDE = ("action_value", "chosen_action_value", "collector", "pose", ("next", "pose"))   # as the trainer's observe


def _learner(bf16: bool, channels_last: bool, device: str, fill: int, threads: int):
    from uwrl.build import make_algo, make_env
    from uwrl.config import compose_config

    cfg = compose_config(["exp=arm_dqn_a", f"algo.bf16={bf16}", f"algo.channels_last={channels_last}",
                          "algo.buffer_size=10000", f"device={device}", f"threads={threads}"])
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
        eager = [_row(device, label, bf16, cl, False, min_s, fill, threads) for label, bf16, cl in variants]
        base = eager[0]["updates_per_s"]
        for r in eager:
            r["ratio_to_fp32"] = r["updates_per_s"] / base
        rows += eager
        if compile_variant and device == "cpu":
            best = max(eager, key=lambda r: r["updates_per_s"])
            label, bf16, cl = next(v for v in variants if v[0] == best["variant"])
            r = _row(device, label, bf16, cl, True, min_s, fill, threads)
            if "updates_per_s" in r:
                r["ratio_to_fp32"] = r["updates_per_s"] / base
                r["ratio_to_eager"] = r["updates_per_s"] / best["updates_per_s"]
            rows.append(r)
    return rows


def _row(device: str, label: str, bf16: bool, cl: bool, compiled: bool, min_s: float, fill: int, threads: int) -> dict:
    cfg, env, algo = _learner(bf16, cl, device, fill, threads)
    A = cfg.algo
    row = {"bench": f"pixel DQN learner, {device}, {label}" + (", torch.compile" if compiled else ""), "device": device,
           "variant": label, "compiled": compiled,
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
        row["updates_per_s"] = _updates_per_s(algo, min_s)
        row["updates_per_frame"] = A.updates_per_frame
        row["frames_per_s"] = _frames_per_s(cfg, env, algo, A.updates_per_frame, min_s)
        row["collect_frames_per_s"] = _frames_per_s(cfg, env, algo, 0.0, min_s)
        return row
    finally:
        env.close()
