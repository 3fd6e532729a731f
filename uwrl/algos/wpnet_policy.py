"""``algo=wpnet``: seed 003's closed loop, a trained WPNet flying ``task=quad_waypoint``.

Every policy step (4 Hz) the network reads the observation's RGB and ``depth`` (the depth net's
prediction when ``perception=`` runs one in the observation path, the simulator's ground truth
with ``perception=none``) and its waypoint (forward, right, down m in the yaw frame + unit
quaternion of the relative yaw) is the task's action, which the task's controller flies as a
position carrot. A waypoint longer than the task's ``max_waypoint`` is shortened to it (the task
refuses longer ones). A frame-stacked WPNet stacks the last observations, ``frame_gap`` policy steps
apart, the first observation of an episode repeated until there are enough.

The network comes from ``algo.checkpoint`` (a WPNet ``model.pt``, ``latest`` or ``latest:<exp>``:
the newest finished run of that training experiment); untrained weights are never used.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import torch

from uwrl.algos.core_policy import CorePolicy, require_waypoint_core
from uwrl.perception.checkpoint import CheckpointError, check_source, load_checkpoint, model_from_checkpoint
from uwrl.perception.models.wpnet import WPNet
from uwrl.registry import ALGOS


@dataclass
class WPNetPolicyConfig:
    """``algo=wpnet``: the trained WPNet of ``checkpoint`` on the observation's RGB and depth."""
    checkpoint: Optional[str] = "latest"  # model.pt | latest (its training experiment's newest run) | latest:<exp>
    depth_key: str = "depth"              # the observation key of the depth it reads
    rgb_key: str = "rgb"
    frame_gap: int = 1                    # frame stacks: policy steps between stacked frames (4 Hz: 0.25 s, as
                                          # the training stacks' 2 frames of the 8 Hz dataset)


@ALGOS.register(WPNet.name, schema=WPNetPolicyConfig, trainer="evaluate")
class WPNetPolicy(CorePolicy):
    """The trained WPNet as a waypoint policy (``act_greedy``); reads its task core (``attach_core``)."""

    def __init__(self, cfg, env=None):
        self.cfg = cfg
        failed = None
        try:
            self.ck = load_checkpoint(cfg.checkpoint, expect=WPNet.name)
        except CheckpointError as e:                 # its file is algo.checkpoint, not the perception slot's
            failed = str(e).replace("perception.checkpoint", "algo.checkpoint")
        if failed:
            raise CheckpointError(failed)
        self.net: WPNet = model_from_checkpoint(self.ck)
        self.checkpoint_path = self.ck["path"]
        self.core = None
        self._stack: Optional[list] = None
        core = getattr(env, "core", None)
        if core is not None:
            self.attach_core(core)

    def attach_core(self, core) -> None:
        require_waypoint_core(core, WPNet.name)
        s, c = self.net.settings, self.cfg
        spaces = core.observation_space.spaces
        keys = {"depth": c.depth_key, "rgb": c.rgb_key}
        missing = [keys[k] for k in self.net.inputs_needed() if keys[k] not in spaces]
        if missing:
            raise ValueError(f"algo={WPNet.name}: the WPNet of {self.checkpoint_path} (input={s.input}) reads "
                             f"{', '.join(missing)}, the observation gives {sorted(spaces)} (fix: algo.depth_key / "
                             f"algo.rgb_key, or a WPNet trained on what the observation has)")
        channels = sum(spaces[keys[k]].shape[0] for k in self.net.inputs_needed()) * s.stacked
        if channels != s.channels:
            raise ValueError(f"algo={WPNet.name}: the WPNet of {self.checkpoint_path} (input={s.input}) takes "
                             f"{s.channels} channels, the observation's {' + '.join(keys[k] for k in self.net.inputs_needed())}"
                             f" give {channels} (fix: a WPNet trained on this observation)")
        check_source(self.ck, None, getattr(core, "camera", None))
        self.core = core
        self._stack, self._resets = None, None

    def _frames(self, obs) -> torch.Tensor:
        """This step's network input: one frame, or the stack (oldest first)."""
        c, s = self.cfg, self.net.settings
        depth = torch.as_tensor(obs[c.depth_key]).float()
        rgb = torch.as_tensor(obs[c.rgb_key]).float() / 255.0 if s.input != "depth" else None
        if s.stacked == 1:
            return self.net.assemble(rgb, depth)
        frame = self.net.assemble(rgb, depth)                       # (B, 4, H, W)
        resets = np.asarray(getattr(self.core, "resets", np.zeros(frame.shape[0])), np.int64).copy()
        span = (s.stacked - 1) * c.frame_gap + 1
        if self._stack is None or self._resets is None or len(self._resets) != len(resets):
            self._stack = [frame.clone() for _ in range(span)]
        else:
            new = resets != self._resets                            # an episode began: fill its history
            self._stack = self._stack[1:] + [frame.clone()]
            for i in np.flatnonzero(new):
                for h in self._stack:
                    h[i] = frame[i]
        self._resets = resets
        return torch.cat(self._stack[::c.frame_gap], 1)

    @torch.no_grad()
    def act_greedy(self, obs):
        pred = self.net(self._frames(obs)).double()
        xyz, q = pred[:, :3], pred[:, 3:]
        limit = float(getattr(getattr(self.core, "s", None), "max_waypoint", np.inf))
        norm = xyz.norm(dim=1, keepdim=True)
        xyz = torch.where(norm > limit, xyz * (limit / norm.clamp_min(1e-12)), xyz)
        return torch.cat([xyz, q / q.norm(dim=1, keepdim=True)], 1).float(), None
