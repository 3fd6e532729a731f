"""The evaluation's loop rate: the fraction of episodes that come back to a state they were in,
on tasks whose core gives a discrete state (the arm's joint lattice); absent elsewhere."""
import numpy as np
import torch

from tests.conftest import compose_cfg
from uwrl.envs.arm_reach import N_ACTIONS, ArmReachBatch, ArmReachSettings
from uwrl.train.evaluate import run_episodes

ARM_A = ["exp=arm_expert_a", "threads=1", "logger.progress=false"]


def test_discrete_state_revisits_exactly_where_the_angles_do():
    """Random moves, clipped at the limits: two steps share a discrete state exactly when the
    angles, tracked here in float64 apart from the core, are equal."""
    core = ArmReachBatch(8, ArmReachSettings(early_end=False, max_steps=10_000, observation="state"), seed=5)
    core.reset()
    rng = np.random.default_rng(1)
    q = core.q.astype(np.float64)
    moves = np.zeros((N_ACTIONS, 3))
    for a in range(N_ACTIONS):
        moves[a, a // 3] = (a % 3 - 1) * core.s.dtheta
    keys, angles = [core.discrete_state().copy()], [q.copy()]
    clipped = 0
    for _ in range(300):
        a = rng.integers(0, N_ACTIONS, 8)
        q_raw = q + moves[a]
        q = np.clip(q_raw, core.lo, core.hi)
        clipped += int((q != q_raw).any(1).sum())
        core.step(a)
        keys.append(core.discrete_state().copy())
        angles.append(q.copy())
    keys, angles = np.stack(keys, 1), np.stack(angles, 1)        # (envs, steps, ...)
    assert clipped > 0                                             # the limits were hit: re-anchoring is exercised
    for i in range(8):
        same_key = (keys[i][:, None] == keys[i][None]).all(-1)
        same_q = np.abs(angles[i][:, None] - angles[i][None]).max(-1) < 1e-6
        assert np.array_equal(same_key, same_q), i
        assert same_q.sum() > len(same_q)                          # a random walk does revisit


def test_a_policy_cycling_between_two_states_loops_every_episode():
    cfg = compose_cfg(ARM_A)
    t = [0]

    def cycle(obs):                       # joint 1 up, then back down: two joint states, forever
        t[0] += 1
        return torch.full((len(obs),), 5 if t[0] % 2 else 3, dtype=torch.int64), None

    m = run_episodes(cfg, cycle, 12, "val")["metrics"]
    assert m["loop_rate"] == 1.0 and m["success_rate"] == 0.0


def test_a_policy_that_never_comes_back_has_no_loops_and_the_planner_none_either():
    from uwrl.build import make_algo, make_env

    cfg = compose_cfg(ARM_A)
    mid = (-1.0 + 1.5) / 2                # joint 0's limits (uwrl.sim.arm2d.ArmGeometry): -1 .. 1.5 rad

    way = []

    def sweep(obs):                       # joint 0 toward its farther limit (>= 1.25 rad away): never back
        if not way:                       # the direction is chosen once, at the start
            way.append(torch.where(obs[:, 0] * np.pi < mid, 2, 0).to(torch.int64))
        return way[0], None

    cfg5 = compose_cfg([*ARM_A, "task.max_steps=5", "task.early_end=false", "task.observation=state"])
    assert run_episodes(cfg5, sweep, 12, "val")["metrics"]["loop_rate"] == 0.0
    # without the seed's summed-reward rule every start has a shortest path (with it, 3 of these 30
    # have none and the planner's fallback cycles), and a shortest path never revisits a state
    cfg = compose_cfg([*ARM_A, "task.reward=potential", "task.early_end=false"])
    planner = make_algo(cfg, make_env(cfg, 1, seed=0))
    m = run_episodes(cfg, planner.act_greedy, 30, "test")["metrics"]
    assert m["success_rate"] == 1.0 and m["loop_rate"] == 0.0


def test_tasks_without_a_discrete_state_report_no_loop_rate():
    cfg = compose_cfg(["exp=auv_waypoint_ppo", "threads=1", "logger.progress=false", "task.max_steps=5"])
    m = run_episodes(cfg, lambda obs: (torch.zeros(len(obs), 5), None), 2, "val")["metrics"]
    assert "loop_rate" not in m
