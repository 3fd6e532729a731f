"""Top-down construction of an experiment from its (validated) config, through the registries."""
from __future__ import annotations

import os

from uwrl.envs.torchrl_env import BatchedTorchEnv
from uwrl.registry import ALGOS, PERCEPTION, SIMS, TASKS, load_all

load_all()


def job_threads(cfg) -> int:
    return cfg.threads if cfg.threads > 0 else (os.cpu_count() or 1)


def make_core(cfg, num_envs: int, seed: int):
    """The batched task core (NumPy) for ``num_envs`` parallel episodes."""
    sim = SIMS.get(cfg.sim.name)(cfg.sim)
    threads = getattr(cfg.sim, "render_threads", 0) or job_threads(cfg)
    return TASKS.get(cfg.task.name)(cfg.task, sim, num_envs, seed, threads)


def make_env(cfg, num_envs: int, seed: int) -> BatchedTorchEnv:
    """The one env factory: task core -> TorchRL face (-> perception transform, when set)."""
    env = BatchedTorchEnv(make_core(cfg, num_envs, seed))
    perception = PERCEPTION.get(cfg.perception.name)(cfg.perception, env.observation_spec)
    if perception is not None:
        raise NotImplementedError("perception in the observation path arrives with the perception suite")
    env.set_seed(seed)
    return env


def make_algo(cfg, env):
    return ALGOS.get(cfg.algo.name)(cfg.algo, env)
