"""``algo=arm_planner``: the privileged expert of the arm task, a shortest-path planner on the
true state (joint angles and target), re-planned every step. It is the upper-bound row of the
arm table and the teacher of ``algo=dagger``.

Every action moves one joint by +-dtheta, so from the start the arm reaches the lattice
``anchor + k * dtheta`` inside the joint limits (a box). With unit-cost axis moves in a box the
shortest path from a lattice point to the goal set (the points with an end effector within
``success_radius`` of the target) is its L1 distance in lattice steps, so one exact
distance-to-goal field per episode is a separable L1 distance transform of the goal mask (two
sweeps per axis, batched over environments). The optimal first actions at a state are the moves
to a neighbour one step nearer the goal. Moves that the joint limits would clip leave the
lattice and are never planned; if a student's move is clipped, the lattice is re-anchored at
the new state. A moving target (agent C) is planned against where it is now: its motion is a
random turn each step, so the task does not know where it will be; the field is recomputed
whenever the target has moved (by more than ``algo.replan_distance``: 0 = every step).

The seed's sign reward ends an episode once its sum drops below -1 (two net "farther" steps),
which cuts 11 % of shortest paths short (measured, 200 test targets of agent A). With
``reward: sign`` the planner therefore plans over (lattice point, credit), credit = summed
reward + 1 capped at ``credit_levels - 1``, where a farther step from credit 0 is not allowed:
a fixed point found by sweep rounds (``rounds``).
"""
from __future__ import annotations

import numpy as np

from uwrl.envs.arm_reach import N_ACTIONS
from uwrl.registry import ALGOS
from uwrl.sim.arm2d import end_effectors
from uwrl.checks import require
from dataclasses import dataclass


@dataclass
class ArmPlannerConfig:
    """The arm task's privileged shortest-path expert (uwrl.algos.arm_planner)."""
    credit_levels: int = 3                # summed sign reward + 1 tracked up to this - 1 (the seed's < -1 rule)
    rounds: int = 4                       # sweep rounds of the credit field (measured: 2 leaves 3 % unplanned, 4 none)
    replan_distance: float = 0.0          # m a moving target may go before the field is redone (0 = every step)

    def __post_init__(self) -> None:
        require(self.credit_levels >= 1 and self.rounds >= 1, "algo.credit_levels and algo.rounds must be >= 1")
        require(self.replan_distance >= 0, "algo.replan_distance must be >= 0")

FAR = np.int16(30_000)          # steps-to-goal of states that cannot reach the goal
ON_LATTICE = 1e-3               # |k - round(k)| below this (in dtheta) counts as a lattice point;
                                # float32 drift over 100 steps is ~1e-4 of dtheta
GOAL_MARGIN = 1e-4              # m inside the success radius, so float32 kinematics in the env agree
SIGN_EPS = 1e-6                 # m: the task's threshold between "closer", "farther" and "equal"


def _sweep_rounds(v: np.ndarray, dd: np.ndarray | None, valid: np.ndarray, rounds: int) -> np.ndarray:
    """In place: ``v`` (N, levels, *grid) int16, 0 on the goal and ``FAR`` elsewhere, becomes the
    fewest lattice steps to the goal from each (credit level, point). ``dd`` (N, *grid): the
    task's distance at each point, whose change makes a step +1 (closer), -1 (farther) or 0 on
    the credit; a farther step from credit 0 is not allowed; credit is capped at the top level.
    ``dd`` None: no credit (one level): the plain L1 distance transform, exact after one round.
    Gauss-Seidel sweeps forth and back along each axis carry a value along a whole run of one
    joint in one pass; rounds repeat until nothing changes or ``rounds`` are done (then every
    finite value is still the length of a feasible path, if not always the shortest)."""
    levels = v.shape[1]
    far = np.int16(FAR)
    for _ in range(rounds if dd is not None else 1):
        changed = False
        for axis in range(3):
            # swept axis first and contiguous; the credit axis padded: level -1 is FAR (a farther
            # step from credit 0 ends the episode), the level above the top repeats the top (cap)
            vv = np.moveaxis(v, 2 + axis, 0)
            pad = np.empty((vv.shape[0], vv.shape[1], levels + 2, *vv.shape[3:]), np.int16)
            pad[:, :, 0] = far
            pad[:, :, 1:-1] = vv
            pad[:, :, -1] = vv[:, :, -1]
            ok = np.ascontiguousarray(np.moveaxis(valid, 1 + axis, 0))[:, :, None]
            if dd is not None:
                d = np.ascontiguousarray(np.moveaxis(dd, 1 + axis, 0))[:, :, None]
                closer_down = d[:-1] < d[1:] - SIGN_EPS                    # step i -> i-1 gets closer
                farther_down = d[:-1] > d[1:] + SIGN_EPS
                before = pad.copy()
            n_j = vv.shape[0]
            for down in (True, False):
                for i in (range(1, n_j) if down else range(n_j - 2, -1, -1)):
                    nxt = pad[i - 1] if down else pad[i + 1]                # the neighbour stepped to
                    if dd is None:
                        cand = nxt[:, 1:-1]
                    else:
                        closer = closer_down[i - 1] if down else farther_down[i]
                        farther = farther_down[i - 1] if down else closer_down[i]
                        cand = np.where(closer, nxt[:, 2:], np.where(farther, nxt[:, :-2], nxt[:, 1:-1]))
                    here = pad[i, :, 1:-1]
                    np.minimum(here, np.where(ok[i], cand + 1, far), out=here)
                    pad[i, :, -1] = here[:, -1]
            if dd is not None:
                changed |= not np.array_equal(before, pad)
            vv[...] = pad[:, :, 1:-1]
        if not changed:
            break
    return v


class JointLattice:
    """Per environment: the lattice through its joint angles, the end effector at every lattice
    point, and the steps-to-goal field for its target (recomputed only when either changed).
    ``credit_levels`` > 1 models the seed's rule that ends an episode once the summed sign
    reward drops below -1: credit = summed reward + 1, from 0 up to ``credit_levels - 1``."""

    def __init__(self, n: int, geometry, dtheta: float, success_radius: float, credit_levels: int = 1,
                 rounds: int = 4, replan_distance: float = 0.0, monotone: bool = False):
        self.g, self.dtheta, self.radius = geometry, float(dtheta), float(success_radius) - GOAL_MARGIN
        self.lo = np.asarray(geometry.joint_low, np.float64)
        self.hi = np.asarray(geometry.joint_high, np.float64)
        self.size = (np.floor((self.hi - self.lo) / self.dtheta + 1e-6) + 1).astype(int)   # points per joint, at most
        self.n, self.levels, self.rounds = n, int(credit_levels), int(rounds)
        # the sign of each step's change of distance matters: with credit levels (the seed's rule), or
        # ``monotone`` with one level: no farther step at all, so a closer one earns nothing to spend
        self.signed = self.levels > 1 or bool(monotone)
        self.replan_distance = float(replan_distance)   # m the target may move before the field is redone
        shape = (n, *self.size)
        self.anchor = np.full((n, 3), np.nan)          # the lattice point of each joint nearest its low limit
        self.count = np.zeros((n, 3), np.int64)        # lattice points inside the limits, per joint
        self.ee_x = np.zeros(shape, np.float32)        # left end effector at each lattice point
        self.ee_y = np.zeros(shape, np.float32)
        self.target = np.full((n, 2), np.nan, np.float32)
        self.dd = np.zeros(shape, np.float32)          # the task's distance (nearer end effector) at each point
        self.steps = np.full((n, self.levels, *self.size), FAR, np.int16)   # lattice steps to the goal

    def index(self, q: np.ndarray, envs: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Lattice index (m, 3) of the joint angles ``q`` (m, 3) of ``envs`` (default: all n) and
        whether they are on the lattice."""
        rows = slice(None) if envs is None else envs
        k = (q - self.anchor[rows]) / self.dtheta
        idx = np.rint(k)
        on = (np.abs(k - idx) < ON_LATTICE).all(1) & (idx >= 0).all(1) & (idx < self.count[rows]).all(1)
        return np.where(np.isfinite(idx), idx, 0).astype(np.int64), on

    def update(self, q: np.ndarray, target: np.ndarray, envs: np.ndarray | None = None) -> np.ndarray:
        """Bring the lattice and field of ``envs`` (default: every env) up to date with ``q`` (n, 3),
        ``target`` (n, 2); returns the lattice indices (m, 3) of their joint angles."""
        envs = np.arange(self.n) if envs is None else np.asarray(envs, np.int64)
        q = np.asarray(q, np.float64)[envs]
        target = np.asarray(target, np.float32)[envs]
        idx, on = self.index(q, envs)
        moved = ~on
        if moved.any():
            self._anchor(envs[moved], q[moved])
            idx, on = self.index(q, envs)
        stale = moved | ~(np.abs(self.target[envs] - target).max(1) <= self.replan_distance)   # NaN: never planned
        if stale.any():
            self._field(envs[stale], target[stale])
        return idx

    def _anchor(self, envs: np.ndarray, q: np.ndarray) -> None:
        d = self.dtheta
        below = np.floor((q - self.lo) / d + ON_LATTICE)               # lattice steps down to the low limit
        self.anchor[envs] = q - below * d
        self.count[envs] = np.floor((self.hi - self.anchor[envs]) / d + ON_LATTICE).astype(np.int64) + 1
        theta = [self.anchor[envs, j, None] + d * np.arange(self.size[j]) for j in range(3)]
        L1, L2, L3 = self.g.link_lengths
        u0 = np.exp(1j * (np.pi / 2 + theta[0]))[:, :, None, None]          # link 1's direction
        u1 = np.exp(1j * theta[1])[:, None, :, None]
        u2 = np.exp(1j * theta[2])[:, None, None, :]
        ee = complex(-self.g.base_x, self.g.base_y) + u0 * (L1 + u1 * (L2 + L3 * u2))
        self.ee_x[envs], self.ee_y[envs] = ee.real, ee.imag
        self.target[envs] = np.nan                                      # the field must follow

    def _field(self, envs: np.ndarray, target: np.ndarray) -> None:
        tx, ty = target[:, 0, None, None, None], target[:, 1, None, None, None]
        x, y = self.ee_x[envs], self.ee_y[envs]
        dy2 = (y - ty) ** 2
        # the right arm mirrors the left about x = 0: its end effector is at T where the left is at (-Tx, Ty)
        dd = np.sqrt(np.minimum((x - tx) ** 2 + dy2, (x + tx) ** 2 + dy2))
        valid = np.ones(dd.shape, bool)
        for j, axis in enumerate((1, 2, 3)):                            # points beyond the upper limit
            inside = np.arange(self.size[j])[None, :] < self.count[envs, j, None]
            shape = [len(envs), 1, 1, 1]
            shape[axis] = self.size[j]
            valid &= inside.reshape(shape)
        goal = valid & (dd < self.radius)
        steps = np.where(goal[:, None], np.int16(0), FAR).astype(np.int16)
        steps = np.broadcast_to(steps, (len(envs), self.levels, *self.size)).copy()
        self.steps[envs] = _sweep_rounds(steps, dd if self.signed else None, valid, self.rounds)
        self.dd[envs] = dd
        self.target[envs] = target

    def plan(self, idx: np.ndarray, credit: np.ndarray | None = None, with_costs: bool = False,
             envs: np.ndarray | None = None):
        """(steps to the goal (m,), optimal first actions (m, 9) bool) of ``envs`` (default: all n)
        at lattice indices ``idx`` and credit levels ``credit`` (m,) (None: the top level);
        ``with_costs``: also the steps to the goal after each action (m, 9), ``FAR`` for the moves
        never planned."""
        rows = np.arange(self.n) if envs is None else np.asarray(envs, np.int64)
        n, top = len(rows), self.levels - 1
        c = np.full(n, top) if credit is None else np.clip(credit, 0, top)
        here = self.steps[rows, c, idx[:, 0], idx[:, 1], idx[:, 2]].astype(np.int64)
        dd_here = self.dd[rows, idx[:, 0], idx[:, 1], idx[:, 2]]
        there = np.full((n, N_ACTIONS), FAR, np.int64)       # steps to the goal after each action
        for a in range(N_ACTIONS):
            step = a % 3 - 1
            if step == 0:
                continue                                                # a no-op never gets nearer
            j = a // 3
            nb = idx.copy()
            nb[:, j] += step
            ok = (nb[:, j] >= 0) & (nb[:, j] < self.count[rows, j])
            nb[:, j] = np.clip(nb[:, j], 0, self.size[j] - 1)
            if self.signed:
                dd_there = self.dd[rows, nb[:, 0], nb[:, 1], nb[:, 2]]
                c_next = c + (dd_there < dd_here - SIGN_EPS) - (dd_there > dd_here + SIGN_EPS)
                ok &= c_next >= 0
                c_next = np.clip(c_next, 0, top)
            else:
                c_next = c
            there[:, a] = np.where(ok, self.steps[rows, c_next, nb[:, 0], nb[:, 1], nb[:, 2]], FAR)
        best = there.min(1, keepdims=True)
        optimal = (there == best) & (best < FAR)
        if with_costs:
            return np.minimum(here, best[:, 0] + 1), optimal, there
        return np.minimum(here, best[:, 0] + 1), optimal


@ALGOS.register("arm_planner", schema=ArmPlannerConfig, trainer="evaluate")
class ArmPlanner:
    """Privileged: it reads the true state of the task core it is attached to (``attach_core``;
    evaluation attaches the core it runs), never the observation."""

    privileged_size = 8          # floats of privileged_state


    def __init__(self, cfg, env=None):
        self.cfg = cfg
        self.core, self.lattice = None, None
        if env is not None and hasattr(env, "core"):
            self.attach_core(env.core)

    def attach_core(self, core) -> None:
        if not hasattr(core, "q") or not hasattr(core, "target"):
            raise ValueError("algo=arm_planner plans on the arm task's joint angles (fix: task=arm_reach)")
        self.core = core
        # the seed's sign reward ends an episode once its sum drops below -1 (task.early_end): plan
        # within that credit; with the rule off every lattice path is open
        self.credit_rule = core.s.reward == "sign" and bool(core.s.early_end)
        levels = int(self.cfg.credit_levels) if self.credit_rule else 1
        self.lattice = JointLattice(core.n, core.g, core.s.dtheta, core.s.success_radius, levels, self.cfg.rounds,
                                    self.cfg.replan_distance)
        self.monotone = None        # the no-farther-step plan, built when costs(monotone=True) first asks

    def plan(self, core=None) -> tuple[np.ndarray, np.ndarray]:
        """(steps to the goal (n,), the set of optimal first actions (n, 9) bool) for every env of
        ``core`` (default: the attached one). Where no lattice point reaches the target (steps
        ``FAR``), the set is the moves that bring the nearer end effector closest now."""
        core = core or self.core
        if core is not self.core:
            self.attach_core(core)
        idx = self.lattice.update(core.q, core.target)
        credit = np.rint(core.ret).astype(np.int64) + 1 if self.credit_rule else None
        steps, optimal = self.lattice.plan(idx, credit)
        stuck = ~optimal.any(1)
        if stuck.any():
            d = self._one_step_distance(core, np.flatnonzero(stuck))
            optimal[stuck] = d <= d.min(1, keepdims=True) + 1e-6
        return steps, optimal

    def costs(self, core=None, lowest_credit: bool = False, monotone: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(the set of optimal first actions (n, 9) bool, the steps to the goal after each action
        (n, 9) float32, ``inf`` for a move that is never planned: a clipped move, a no-op, or one
        the seed's sign-reward rule would end the episode on). Where no lattice point reaches the
        target, the costs are 0 on the fallback set of :meth:`plan` and ``inf`` elsewhere.
        Two ways (sign reward) to make the costs depend on the image alone, not on the summed
        reward the student cannot see, wherever that still reaches the goal:
        ``lowest_credit``: plan as if the episode's credit were spent (no farther step now; a
        closer one earns one). Followed step by step it is not consistent: re-planned after a
        closer step at credit 0 again, the plan may change, and greedy cycles follow (measured:
        0.86 success following its optimal sets against 0.98 for the planner).
        ``monotone``: the shortest path that never steps farther (a plan of its own, consistent:
        after any of its optimal moves the plan goes on along the same path; such a path exists from
        85 % of agent A's starts); from states with no such path, the true credit's costs
        (measured: 0.98 success following its optimal sets, as the planner)."""
        core = core or self.core
        if core is not self.core:
            self.attach_core(core)
        credit = np.rint(core.ret).astype(np.int64) + 1 if self.credit_rule else None
        if self.credit_rule and monotone:
            if self.monotone is None:
                self.monotone = JointLattice(core.n, core.g, core.s.dtheta, core.s.success_radius, 1,
                                             self.cfg.rounds, self.cfg.replan_distance, monotone=True)
            _, optimal, there = self.monotone.plan(self.monotone.update(core.q, core.target), None, with_costs=True)
            # the credit field only where no monotone path is left: it costs twice the monotone one
            # (three credit levels), and most states never need it
            envs = np.flatnonzero(~optimal.any(1))
            if len(envs):
                idx = self.lattice.update(core.q, core.target, envs)
                _, optimal[envs], there[envs] = self.lattice.plan(idx, credit[envs], with_costs=True, envs=envs)
        else:
            idx = self.lattice.update(core.q, core.target)
            _, optimal, there = self.lattice.plan(idx, credit, with_costs=True)
            if self.credit_rule and lowest_credit:
                _, opt0, there0 = self.lattice.plan(idx, np.zeros(core.n, np.int64), with_costs=True)
                ok = opt0.any(1)
                optimal[ok], there[ok] = opt0[ok], there0[ok]
        cost = np.where(there < FAR, there, np.inf).astype(np.float32)
        stuck = ~optimal.any(1)
        if stuck.any():
            d = self._one_step_distance(core, np.flatnonzero(stuck))
            optimal[stuck] = d <= d.min(1, keepdims=True) + 1e-6
            cost[stuck] = np.where(optimal[stuck], 0.0, np.inf)
        return optimal, cost

    def privileged_state(self, core=None) -> np.ndarray:
        """(n, 8) float32: both end effectors and the target (m), and the target relative to the
        nearer end effector (m): what the student must read off its frames to act."""
        core = core or self.core
        ee = end_effectors(core.q, core.g)                                     # (n, 2, 2)
        rel = core.target[:, None] - ee
        near = np.linalg.norm(rel, axis=-1).argmin(1)
        return np.concatenate([ee.reshape(-1, 4), core.target, rel[np.arange(core.n), near]], 1).astype(np.float32)

    def _one_step_distance(self, core, envs: np.ndarray) -> np.ndarray:
        """(len(envs), 9): the nearer end effector's distance to the target after each action."""
        q = np.clip(core.q[envs, None] + core.moves[None], core.lo, core.hi).reshape(-1, 3)
        ee = end_effectors(q, core.g).reshape(len(envs), N_ACTIONS, 2, 2)
        return np.linalg.norm(ee - core.target[envs, None, None], axis=-1).min(-1)

    def choose(self, optimal: np.ndarray, core=None) -> np.ndarray:
        """One action per env from its optimal set: the one that brings the end effector nearest
        now (a shortest path that also looks good to the seed's sign reward)."""
        core = core or self.core
        d = self._one_step_distance(core, np.arange(core.n))
        return np.where(optimal, d, np.inf).argmin(1)

    def labels(self, core=None) -> np.ndarray:
        """Distillation labels: the set of optimal first actions (n, 9) bool."""
        return self.plan(core)[1]

    def action_from_labels(self, labels: np.ndarray, core=None) -> np.ndarray:
        return self.choose(labels, core)

    def act_greedy(self, obs=None):
        import torch

        _, optimal = self.plan()
        return torch.as_tensor(self.choose(optimal)), None

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, sd: dict) -> None:
        pass
