"""Where a trainer's batches come from (``trainer.collector``): the envs stepped in this process
(``local``, TorchRL's Collector), in worker processes (``multiprocess``, TorchRL's
MultiSyncCollector, or its MultiAsyncCollector with ``trainer.collector_sync=false``) or in Ray actors (``ray``, TorchRL's RayCollector on the local head of
uwrl.tune.cluster or an existing cluster). Every kind yields batches shaped [envs, T], env-major
as the local collector's, so the trainers and the EpisodeTracker see one layout; a worker killed
by a signal is replaced and collection goes on. Settings and measurements: docs/scaling.md."""
from __future__ import annotations

import collections
import contextlib
import functools
import sys
from typing import Any, Iterator

import torch

from uwrl.train.run import Interrupted


def worker_env(cfg: dict, num_envs: int, seed: int):
    """One worker's env, built in the worker from a plain-container config (picklable, unlike a
    DictConfig bound to its Hydra schema or a lambda)."""
    from omegaconf import OmegaConf

    import uwrl.envs  # noqa: F401  (the tasks, sims and perception models register themselves: make_env's builders)
    import uwrl.perception  # noqa: F401
    import uwrl.sim  # noqa: F401
    from uwrl.build import make_env

    cfg = OmegaConf.create(cfg)
    torch.set_num_threads(max(1, int(cfg.get("threads", 1) or 1)))
    return make_env(cfg, num_envs, seed)


def worker_seed(seed: int, worker: int, workers: int, frames: int, generation: int) -> int:
    """Worker ``worker``'s env seed, in the run seed's split (the scene seeds a task derives from
    it stay there): the split is cut into ``workers`` blocks and worker ``w`` starts ``w`` blocks
    after the run's seed, so the first worker of a fresh run steps collector=local's episodes and
    tasks that number scenes from the seed upwards (the obstacle field) give each worker its own
    scenes. A resumed run or a rebuilt collector starts ``frames`` (collected so far, at least
    the scenes each worker used) + ``generation`` further on instead of replaying them."""
    from uwrl.splits import SPLITS

    seed = int(seed)
    lo, hi = next(((lo, hi) for lo, hi in SPLITS.values() if lo <= seed < hi), (0, 2**31 - 1))
    span = hi - lo
    return lo + (seed - lo + worker * (span // workers) + int(frames) + int(generation)) % span


def make_collector(cfg, env, policy, total_frames: int, start_frames: int, **kwargs):
    """The collector for ``total_frames`` more frames (``start_frames`` already collected).
    ``kwargs`` are TorchRL Collector arguments (init_random_frames, exploration_type); with
    ``trainer.collector=local`` they reach torchrl's Collector exactly as given."""
    T = cfg.trainer
    kind = T.get("collector", "local")
    if kind == "local":
        from torchrl.collectors import Collector

        return Collector(env, policy, frames_per_batch=T.frames_per_batch, total_frames=total_frames,
                         auto_register_policy_transforms=False, **kwargs)
    return WorkerCollector(cfg, policy, total_frames, start_frames, kwargs)


def tagged_async_collector(*args, **kwargs):
    """TorchRL's asynchronous multi-process collector, remembering which worker delivered the last
    batch (its iterator knows, its batches do not), so batches can be put back in env order."""
    from torchrl.collectors import MultiAsyncCollector

    class WorkerTaggedAsyncCollector(MultiAsyncCollector):
        last_worker = -1

        def _get_from_queue(self, timeout=None):
            idx, j, out = super()._get_from_queue(timeout=timeout)
            self.last_worker = idx
            return idx, j, out

    return WorkerTaggedAsyncCollector(*args, **kwargs)


def _signalled(exitcode) -> bool:
    return exitcode is not None and exitcode < 0


class WorkerCollector:
    """``trainer.collector_workers`` workers, each stepping ``num_envs / collector_workers`` envs
    built by :func:`worker_env`; one batch of ``frames_per_batch`` frames (all workers together)
    per iteration, the policy's weights (parameters and buffers, e.g. DQN's epsilon) pushed to the
    workers every ``trainer.weight_sync_every`` batches. A worker killed by a signal (a SIGKILL,
    the OOM killer, a lost Ray actor) makes TorchRL's collector fail; the collector is then rebuilt
    with fresh workers (new env streams, the current weights) and the run goes on, up to
    ``trainer.collector_restarts`` times. An exception raised inside a worker's env is a bug, not a
    lost worker, and propagates."""

    def __init__(self, cfg, policy, total_frames: int, start_frames: int, kwargs: dict[str, Any]):
        from omegaconf import OmegaConf

        T = cfg.trainer
        self.kind, self.workers = T.collector, int(T.collector_workers)
        self.frames_per_batch, self.num_envs = int(T.frames_per_batch), int(T.num_envs)
        self.sync_every, self.max_restarts = int(T.weight_sync_every), int(T.collector_restarts)
        self.synchronous = bool(T.get("collector_sync", True))
        self.pending: list[collections.deque] = []
        self.address = T.get("collector_address", "") or None
        self.cfg = OmegaConf.to_container(cfg, resolve=True)
        self.seed, self.exp = int(cfg.seed), cfg.exp_name
        self.policy, self.kwargs = policy, dict(kwargs)
        self.random_frames = int(self.kwargs.pop("init_random_frames", 0) or 0)
        self.total, self.start, self.frames = int(total_frames), int(start_frames), 0
        self.generation, self.batches, self.restarts = 0, 0, 0
        self.inner, self.stack = None, contextlib.ExitStack()
        if self.kind == "ray":
            from uwrl.tune.cluster import ray_cluster

            self.stack.enter_context(ray_cluster(self.address, log_to_driver=False))

    # -- building ------------------------------------------------------------------------------
    def env_fns(self) -> list:
        n, done = self.num_envs // self.workers, self.start + self.frames
        return [functools.partial(worker_env, self.cfg, n, worker_seed(self.seed, i, self.workers, done, self.generation))
                for i in range(self.workers)]

    def _build(self):
        remaining = self.total - self.frames
        random_frames = max(0, self.random_frames - self.frames)
        if self.kind == "multiprocess" and not self.synchronous:
            from torchrl.weight_update import MultiProcessWeightSyncScheme

            self.pending = [collections.deque() for _ in range(self.workers)]
            # endless: this class stops at total_frames, counting only the frames it has assembled
            return tagged_async_collector(
                self.env_fns(), self.policy, frames_per_batch=self.frames_per_batch // self.workers, total_frames=-1,
                init_random_frames=random_frames, num_threads=torch.get_num_threads(),
                weight_sync_schemes={"policy": MultiProcessWeightSyncScheme()},
                auto_register_policy_transforms=False, **self.kwargs)
        if self.kind == "multiprocess":
            from torchrl.collectors import MultiSyncCollector
            from torchrl.weight_update import MultiProcessWeightSyncScheme

            # weights copied to each worker on update_policy_weights_ (TorchRL's default on CPU is
            # shared memory, where the workers read every optimizer step and no interval applies)
            return MultiSyncCollector(self.env_fns(), self.policy, frames_per_batch=self.frames_per_batch,
                                      total_frames=remaining, init_random_frames=random_frames, cat_results=0,
                                      num_threads=torch.get_num_threads(),   # else TorchRL lowers this process's threads
                                      weight_sync_schemes={"policy": MultiProcessWeightSyncScheme()},
                                      auto_register_policy_transforms=False, **self.kwargs)
        from torchrl.collectors import Collector
        from torchrl.collectors.distributed import RayCollector

        per_worker = self.frames_per_batch // self.workers
        kwargs = {"frames_per_batch": per_worker, "auto_register_policy_transforms": False,
                  "init_random_frames": -(-random_frames // self.workers), **self.kwargs}
        return RayCollector(self.env_fns(), self.policy, collector_class=Collector, collector_kwargs=kwargs,
                            remote_configs={"num_cpus": 1, "max_restarts": 0}, num_collectors=self.workers,
                            frames_per_batch=self.frames_per_batch, total_frames=remaining, sync=True)

    # -- failures ------------------------------------------------------------------------------
    def _lost_worker(self, e: BaseException) -> str | None:
        """What was lost when ``e`` is a worker killed from outside, else None (a real error)."""
        if self.kind == "multiprocess":
            codes = [getattr(p, "_popen", None) and p._popen.poll() for p in getattr(self.inner, "procs", [])]
            dead = [f"worker {i} (signal {-c})" for i, c in enumerate(codes) if _signalled(c)]
            return ", ".join(dead) or None
        from ray.exceptions import RayActorError

        return f"a Ray actor ({type(e).__name__})" if isinstance(e, RayActorError) else None

    def _check_alive(self) -> None:
        if self.kind == "multiprocess":
            from torchrl._utils import _check_for_faulty_process

            _check_for_faulty_process(self.inner.procs)

    def _drop(self) -> None:
        inner, self.inner = self.inner, None
        if inner is not None:
            with contextlib.suppress(Exception):
                if self.kind == "ray":
                    inner.shutdown(shutdown_ray=False)
                else:
                    inner.shutdown(raise_on_error=False)

    # -- the loop ------------------------------------------------------------------------------
    def __iter__(self) -> Iterator:
        while self.frames < self.total:
            try:
                if self.inner is None:
                    self.inner, sync = self._build(), False
                    it = iter(self.inner)
                if sync:
                    self._check_alive()                 # a dead worker would never acknowledge the weights
                    self.inner.update_policy_weights_()
                batch = next(it) if self.synchronous else self._assemble(it)
            except StopIteration:
                break
            except Interrupted:                         # SIGINT/SIGTERM: the trainer checkpoints and exits
                raise
            except Exception as e:
                lost = self._lost_worker(e)
                if lost is None or self.restarts >= self.max_restarts:
                    self._drop()
                    raise
                self.restarts += 1
                self.generation += 1
                print(f"uwrl: {self.exp}: collector lost {lost} at {self.start + self.frames} frames; rebuilding "
                      f"its {self.workers} workers ({self.restarts}/{self.max_restarts} restarts)", file=sys.stderr)
                self._drop()
                continue
            if self.kind == "ray":                      # [workers, envs, T] -> [workers * envs, T]
                batch = batch.reshape(-1, *batch.shape[2:])
            self.frames += batch.numel()
            self.batches += 1
            yield batch                                 # the trainer learns from it; then the new weights go out
            sync = self.batches % self.sync_every == 0
        self.shutdown()

    def _assemble(self, it):
        """One [envs, T] batch from the asynchronous workers: the next pending batch of every worker,
        stacked in worker order (env-major as the synchronous layout). A worker that is ahead
        keeps collecting; its extra batches wait here for the others'."""
        while not all(self.pending):
            part = next(it)
            self.pending[self.inner.last_worker].append(part)
        return torch.cat([q.popleft() for q in self.pending], dim=0)

    def shutdown(self, *args, **kwargs) -> None:
        self._drop()
        self.stack.close()
