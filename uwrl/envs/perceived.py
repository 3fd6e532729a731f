"""Perception in the observation path, as env faces: a task core whose observations pass through
a frozen perception model (:class:`PerceivedCore`, what training, evaluation and the bench step),
and the same for a Gymnasium env (:class:`PerceptionWrapper`). The model's work is the
:class:`~uwrl.perception.observe.PerceptionObserver`'s; these only decide where it runs."""
from __future__ import annotations

import inspect

import gymnasium as gym
import numpy as np

from uwrl.perception.observe import PerceptionObserver, gt_key, pool_factors


def accepts_active(core) -> bool:
    """Whether ``core.step`` can leave finished episodes standing (``step(a, active=mask)``)."""
    inner = getattr(core, "inner", None)
    if inner is not None:
        return accepts_active(inner)
    return "active" in inspect.signature(core.step).parameters


def perceived_space(space: gym.Space, observer: PerceptionObserver) -> gym.spaces.Dict:
    """``space`` (one env's) with the observer's map under ``out_key``; a ground truth found
    there moves to ``<out_key>_gt``."""
    spaces = dict(space.spaces) if isinstance(space, gym.spaces.Dict) else {observer.in_key: space}
    if observer.in_key not in spaces:
        raise ValueError(f"perception reads observation key '{observer.in_key}', the env gives {sorted(spaces)} "
                         f"(fix: task.observation=both or rgb, or perception.observe.in_key=<one of them>)")
    shape = tuple(observer.out_shape(spaces[observer.in_key].shape))
    gt = spaces.get(observer.out_key)
    if gt is not None and tuple(gt.shape[-2:]) != shape[1:]:   # the observer min-pools its map to the task's size
        pool_factors(shape[1:], gt.shape[-2:], observer.out_key)
        shape = (shape[0], *gt.shape[-2:])
    if observer.out_key in spaces:
        spaces[gt_key(observer.out_key)] = spaces[observer.out_key]
    spaces[observer.out_key] = gym.spaces.Box(np.float32(0.0), np.float32(observer.high), shape, np.float32)
    return gym.spaces.Dict(spaces)


class PerceivedCore:
    """A batched task core whose every observation (reset and step) carries the perception map:
    the policy reads the prediction, never the ground truth. Everything else is the inner core's
    (attributes read through). With ``step(a, active=mask)`` the model runs on the active rows
    only; the others keep their last map."""

    def __init__(self, core, observer: PerceptionObserver):
        self.inner, self.observer = core, observer
        self._dict = isinstance(core.observation_space, gym.spaces.Dict)
        self.observation_space = perceived_space(core.observation_space, observer)
        self._last: dict | None = None

    @property
    def obs_key(self) -> str:
        """The key the policy's main observation lies under: the inner core's, or the camera
        images' key when the inner observation was a single array."""
        return getattr(self.inner, "obs_key", self.observer.in_key) if self._dict else self.observer.in_key

    def __getattr__(self, name):
        if name == "inner":             # not set yet (unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.inner, name)

    def _perceive(self, obs, rows: np.ndarray | None = None) -> dict:
        obs = obs if self._dict else {self.observer.in_key: obs}
        if rows is None or self._last is None or rows.all():
            self._last = self.observer(obs)
            return self._last
        idx = np.flatnonzero(rows)
        key = self.observer.out_key
        out = dict(obs)                  # the core's observation; only the map of a standing row is its last
        if key in obs:
            out[gt_key(key)] = obs[key]
        out[key] = self._last[key].copy()
        out[key][idx] = self.observer({k: v[idx] for k, v in obs.items()})[key]
        self._last = out
        return out

    def reset(self, *args, **kwargs):
        return self._perceive(self.inner.reset(*args, **kwargs))

    def step(self, action, active: np.ndarray | None = None):
        if active is not None and accepts_active(self.inner):
            obs, r, term, trunc, info = self.inner.step(action, active=active)
            return self._perceive(obs, active), r, term, trunc, info
        obs, r, term, trunc, info = self.inner.step(action)
        return self._perceive(obs), r, term, trunc, info


class PerceptionWrapper(gym.ObservationWrapper):
    """Gymnasium face: the observation (a ``Dict`` when the env gives one) gains the model's map
    under ``out_key`` (the ground truth there, if any, moves to ``<out_key>_gt``)."""

    def __init__(self, env: gym.Env, observer: PerceptionObserver):
        super().__init__(env)
        self.observer = observer
        self.observation_space = perceived_space(env.observation_space, observer)
        self._dict = isinstance(env.observation_space, gym.spaces.Dict)

    def observation(self, obs):
        batch = {k: np.asarray(v)[None] for k, v in (obs.items() if self._dict else [(self.observer.in_key, obs)])}
        out = self.observer(batch)
        return {k: v[0] for k, v in out.items()}
