"""One episode's record, built step by step, in the form :meth:`uwrl.train.run.Run.record_episode`
writes: states s_0 .. s_T (camera frame or state vector, pose, image maps) and the T transitions
between them (action, reward, done, Q-values). Training episodes (from collector batches) and
evaluation episodes (from the core) are both built here."""
from __future__ import annotations

import numpy as np


class EpisodeBuilder:
    """``state(...)`` for every visited state, ``step(...)`` for every transition, ``end(...)``
    for the finished record. ``camera``: states carry a camera frame (else the state vector);
    ``maps``: states also carry {topic: image} maps (depth, transmission, the policy's drawing)."""

    def __init__(self, camera: bool, maps: bool = False):
        self.camera, self.maps = bool(camera), bool(maps)
        self.ep: dict = {"frames": [], "pose": [], "action": [], "reward": [], "done": [], "q": [],
                         **({"images": []} if maps else {}), **({} if camera else {"state": []})}

    def state(self, pose, frame=None, state=None, images: dict | None = None) -> None:
        ep = self.ep
        ep["pose"].append(np.array(pose, copy=True))
        if self.camera and frame is not None:
            ep["frames"].append(np.array(frame))
        if state is not None:          # a camera episode's state vector rides beside its frames (a Dict's "state")
            ep.setdefault("state", []).append(np.array(state, copy=True))
        if self.maps:
            ep["images"].append(dict(images or {}))

    def draw(self, images: dict) -> None:
        """What the policy drew on the latest state (it goes with the frame it acted on)."""
        if self.maps and self.ep["images"]:
            self.ep["images"][-1].update(images)

    def step(self, action, reward: float, done: bool, q=None) -> None:
        ep = self.ep
        ep["action"].append(action)
        ep["reward"].append(float(reward))
        ep["done"].append(bool(done))
        ep["q"].append(None if q is None else np.array(q, copy=True))

    def end(self, ret: float, success: bool, **info) -> dict:
        self.ep.update(ret=float(ret), success=bool(success), **info)
        return self.ep
