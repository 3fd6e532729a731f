"""Top-down construction of an experiment from its (validated) config, through the registries
(filled by uwrl.components, which uwrl.config imports to compose any config)."""
from __future__ import annotations

import os

from uwrl.device import resolve_device
from uwrl.envs.perceived import PerceivedCore
from uwrl.envs.torchrl_env import BatchedTorchEnv
from uwrl.perception.builders import build_perception
from uwrl.registry import ALGOS, SIMS, TASKS
from uwrl.sim.randomize import randomization_of


def job_threads(cfg) -> int:
    return cfg.threads if cfg.threads > 0 else (os.cpu_count() or 1)


def typed(node, group: str):
    """A config node as its validated dataclass (the schema its registry entry declares), so a
    builder reads typed fields and never converts a DictConfig again. A node loaded from a run's
    config.yaml (plain YAML, no schema) gets its schema back first."""
    from omegaconf import DictConfig, OmegaConf

    if not isinstance(node, DictConfig):
        return node
    if OmegaConf.get_type(node) in (dict, None):
        from uwrl.schemas import schema_of

        schema = schema_of(group, node)
        if schema is not None:
            from omegaconf.errors import OmegaConfBaseException

            try:
                node = OmegaConf.merge(OmegaConf.structured(schema), node)
            except OmegaConfBaseException as e:   # a key or value the schema does not have
                first = str(e).strip().splitlines()[0]
                raise ValueError(f"{group}: {first} (fix: check the key against conf/{group}/{node.get('name')}.yaml)") from None
    return OmegaConf.to_object(node)


def make_sims(cfg, num_envs: int, sim_cfg=None):
    """The sims of ``cfg.sim`` (``sim_cfg``: its typed node, when already at hand) through the sim
    registry: one per env when the task declares ``sim_per_env`` (a PyBullet world each), else
    one shared by all envs."""
    sim_cfg = typed(cfg.sim, "sim") if sim_cfg is None else sim_cfg
    build_sim = SIMS.get(cfg.sim.name)
    if TASKS.entry(cfg.task.name).info.get("sim_per_env"):
        return [build_sim(sim_cfg) for _ in range(num_envs)]
    return build_sim(sim_cfg)


def make_task_core(cfg, num_envs: int, seed: int):
    """The batched task core (NumPy) for ``num_envs`` parallel episodes, without perception."""
    sim_cfg = typed(cfg.sim, "sim")
    threads = getattr(sim_cfg, "render_threads", 0) or job_threads(cfg)
    core = TASKS.get(cfg.task.name)(typed(cfg.task, "task"), make_sims(cfg, num_envs, sim_cfg), num_envs, seed,
                                    threads)
    randomize = randomization_of(cfg)
    if randomize.active:
        if not hasattr(core, "set_domain"):
            raise ValueError(f"task={cfg.task.name} has no domain randomisation (fix: randomize=none, or an underwater task)")
        core.set_domain(randomize)
    return core


def make_observer(cfg, core):
    """The frozen perception model of ``cfg.perception`` as a :class:`PerceptionObserver` for
    ``core``'s camera, or None for ``perception=none``."""
    model = build_perception(cfg.perception)
    if model is None:
        return None
    from uwrl.perception.checkpoint import check_source
    from uwrl.perception.observe import PerceptionObserver

    o = cfg.perception.observe
    camera = getattr(core, "camera", None)
    check_source({"source": model.source, "model": model.name, "path": model.checkpoint_path}, cfg.sim.name, camera)
    return PerceptionObserver(model, in_key=o.in_key, out_key=o.out_key, batch_size=o.batch, bf16=o.bf16,
                              channels_last=o.channels_last, max_depth=float(getattr(camera, "far", 30.0)))


def make_core(cfg, num_envs: int, seed: int):
    """The one env builder: the task core on its sims, its observations through ``cfg.perception``
    when one is set. Training (``make_env``, its TorchRL face), evaluation, the bench and the
    Gymnasium faces all step what this builds."""
    core = make_task_core(cfg, num_envs, seed)
    observer = make_observer(cfg, core)
    return core if observer is None else PerceivedCore(core, observer)


def make_env(cfg, num_envs: int, seed: int):
    """The TorchRL face of :func:`make_core`, seeded."""
    env = BatchedTorchEnv(make_core(cfg, num_envs, seed))
    env.set_seed(seed)
    return env


def make_algo(cfg, env):
    """The algorithm of ``cfg.algo`` on ``env``; one that declares ``device=True`` in its registry
    entry gets the root config's device (``device=auto`` leaves the others on the CPU)."""
    entry = ALGOS.entry(cfg.algo.name)
    name = cfg.get("device", "cpu") or "cpu"
    device = resolve_device(name)
    if entry.info.get("device"):
        return entry.builder(typed(cfg.algo, "algo"), env, device=device)
    if device.type != "cpu" and name != "auto":
        raise ValueError(f"algo {cfg.algo.name} runs on the CPU only, not device={name} (fix: device=cpu or device=auto)")
    return entry.builder(typed(cfg.algo, "algo"), env)
