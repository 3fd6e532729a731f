"""The arm task's privileged planner (algo=arm_planner) and DAgger distillation (algo=dagger,
trainer=distill): the planner is optimal against an independent search, its sets hold only
optimal moves, the set loss wants mass on the set, and a tiny distillation runs and resumes."""
import collections
import json
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from uwrl.algos.arm_planner import FAR, ArmPlanner
from uwrl.algos.dagger import action_loss, set_loss
from uwrl.envs.arm_reach import ArmReachBatch, ArmReachSettings
from uwrl.sim.arm2d import end_effectors

PLAN = SimpleNamespace(credit_levels=3, rounds=4, replan_distance=0.0)


def _core(n=3, seed=5, **settings):
    core = ArmReachBatch(n, ArmReachSettings(**settings), seed=seed)
    core.reset()
    return core


def _brute_force_steps(core, i, credit_rule: bool, max_depth=60, monotone=False):
    """Breadth-first search over the env's own moves (joint +-dtheta inside the limits), goal =
    the env's success test, credit = summed sign reward + 1 (a farther step from 0 ends the
    episode) when ``credit_rule``, no farther step at all when ``monotone``; returns the fewest
    steps to success."""
    g, d = core.g, core.s.dtheta
    lo, hi = np.asarray(g.joint_low), np.asarray(g.joint_high)
    q0, target = core.q[i].astype(np.float64), core.target[i]

    def dist(k):
        q = (q0 + np.asarray(k) * d)[None].astype(np.float32)
        return float(np.linalg.norm(end_effectors(q, g)[0] - target, axis=-1).min())

    cache = {}
    start = ((0, 0, 0), 1 if credit_rule else 0)
    queue, seen = collections.deque([(start, 0)]), {start}
    while queue:
        (k, c), depth = queue.popleft()
        if depth >= max_depth:
            break
        dk = cache.setdefault(k, dist(k))
        for j in range(3):
            for s in (-1, 1):
                k2 = list(k)
                k2[j] += s
                k2 = tuple(k2)
                if not lo[j] <= q0[j] + k2[j] * d <= hi[j]:
                    continue
                d2 = cache.setdefault(k2, dist(k2))
                if monotone and d2 > dk + 1e-6:
                    continue
                if d2 < core.s.success_radius:
                    return depth + 1
                c2 = min(2, c + (d2 < dk - 1e-6) - (d2 > dk + 1e-6)) if credit_rule else 0
                if c2 < 0 or (k2, c2) in seen:
                    continue
                seen.add((k2, c2))
                queue.append(((k2, c2), depth + 1))
    return None


@pytest.mark.slow
@pytest.mark.parametrize("reward, early_end", [("potential", True), ("sign", True), ("sign", False)])
def test_planner_is_optimal_and_its_plan_arrives_in_exactly_its_steps(reward, early_end):
    # potential reward at a 100 m scale: its "summed reward < -1" rule cannot bind, the plan is a pure distance;
    # the sign reward with task.early_end=false: no credit either (the rule is off)
    core = _core(n=2, seed=11, reward=reward, reward_scale=100.0, min_start_distance=0.3, early_end=early_end)
    planner = ArmPlanner(PLAN)
    planner.attach_core(core)
    steps, _ = planner.plan()
    for i in range(2):
        assert steps[i] == _brute_force_steps(core, i, credit_rule=reward == "sign" and early_end)
    arrived = np.full(2, -1)
    for t in range(int(steps.max())):
        _, optimal = planner.plan()
        _, _, term, _, info = core.step(planner.choose(optimal))
        first = info["success"] & (arrived < 0)
        arrived[first] = t + 1
        assert not (term & ~info["success"]).any()          # the seed's sign-reward rule never ends it
    assert (arrived == steps).all()


def test_optimal_set_is_the_moves_one_step_nearer_the_goal():
    core = _core(n=16, seed=3, reward="potential", reward_scale=100.0)   # no credit: a pure distance field
    planner = ArmPlanner(PLAN)
    planner.attach_core(core)
    rng = np.random.default_rng(0)
    for _ in range(5):
        steps, optimal = planner.plan()
        assert optimal.any(1).all() and not optimal[:, [1, 4, 7]].any()     # no-ops are never optimal
        for a in range(9):
            if a % 3 == 1:
                continue
            probe = ArmReachBatch(16, core.s, core.g, seed=0)
            probe.q, probe.target = core.q.copy(), core.target.copy()
            probe.q[:, a // 3] += (a % 3 - 1) * core.s.dtheta
            inside = (probe.q >= probe.lo).all(1) & (probe.q <= probe.hi).all(1)
            after, _ = ArmPlanner(PLAN).plan(probe)
            nearer = inside & (after == steps - 1)
            assert np.array_equal(optimal[:, a], nearer), a
        core.step(rng.integers(0, 9, 16))                  # off the expert's path, still on the lattice


def test_an_unreachable_target_falls_back_to_the_nearest_move():
    core = _core(n=1, seed=2)
    core.target[:] = (0.0, 3.1)                             # above both arms' reach
    planner = ArmPlanner(PLAN)
    steps, optimal = planner.plan(core)
    assert steps[0] == FAR and optimal.sum() >= 1


def test_set_loss_wants_all_mass_on_the_optimal_set():
    optimal = torch.tensor([[True, True, False, False]])
    inside = torch.tensor([[3.0, -1.0, 0.0, 0.0]])          # mass on one optimal action
    split = torch.tensor([[1.0, 1.0, 0.0, 0.0]])            # the same set, mass spread inside it
    outside = torch.tensor([[0.0, 0.0, 3.0, 0.0]])
    assert set_loss(outside, optimal) > set_loss(split, optimal)
    assert set_loss(inside, optimal) < set_loss(outside, optimal)
    p_set = torch.softmax(split, -1)[0, :2].sum()
    assert torch.isclose(set_loss(split, optimal), -torch.log(p_set))
    logits = torch.zeros(1, 4, requires_grad=True)
    set_loss(logits, optimal).backward()
    assert (logits.grad[0, :2] < 0).all() and (logits.grad[0, 2:] > 0).all()   # descent raises the set
    assert action_loss(torch.tensor([[1.0, 2.0]]), torch.tensor([[1.0, 0.0]])) == 4.0



@pytest.mark.parametrize("name, features", [
    ("arm_cnn", 64 * 7 * 7),       # 84 -> 41 (4/2) -> 20 (3/2) -> 9 (3/2) -> 7 (3/1), 64 channels
    ("arm_cnn_s4", 32 * 7 * 7),    # 84 -> 20 (8/4) -> 9 (4/2) -> 7 (3/1), 32 channels
])
def test_arm_students_read_frames_and_coordinates_at_84x84(name, features):
    from uwrl.algos.networks import build_q_network

    net = build_q_network(name, (1, 84, 84), 9, dueling=False, hidden=256)
    assert net.torso.out_dim == features
    assert net.torso.net[0].in_channels == 1 + 2                  # the frame and the two coordinate maps
    x = torch.randint(0, 256, (5, 1, 84, 84), dtype=torch.uint8)
    assert net(x).shape == (5, 9)

@pytest.mark.slow
def test_tiny_distillation_runs_records_and_resumes(train_tiny, tmp_path):
    _, run_dir = train_tiny("arm_distill_a", extra=["trainer.total_frames=96"])
    before = json.loads((run_dir / "history.json").read_text())
    rows = {k for r in before for k in r}
    assert {"train/loss", "train/agreement", "train/beta", "eval/success_rate"} <= rows
    assert (run_dir / "checkpoints" / "last.pt").is_file()
    final, _ = train_tiny("arm_distill_a", extra=["trainer.total_frames=192", f"resume={run_dir}"],
                          run_dir=tmp_path / "hydra-new")
    after = json.loads((run_dir / "history.json").read_text())
    assert after[:len(before)] == before and after[-1]["frames"] >= 192
    assert 0.0 <= final["eval/success_rate"] <= 1.0
    betas = [r["train/beta"] for r in after if "train/beta" in r]
    assert betas == sorted(betas, reverse=True) and betas[-1] < betas[0]       # expert share annealed


def test_arm_expert_reaches_the_targets(train_tiny):
    final, _ = train_tiny("arm_expert_a")
    assert final["eval/success_rate"] == 1.0


def test_cost_labels_weigh_each_move_by_its_steps_to_the_goal():
    from uwrl.algos.dagger import cost_labels, soft_loss

    core = _core(n=8, seed=4, reward="potential", reward_scale=100.0)    # no credit: costs are the plain field
    planner = ArmPlanner(PLAN)
    planner.attach_core(core)
    steps, optimal = planner.plan()
    opt2, cost = planner.costs()
    assert np.array_equal(optimal, opt2) and np.isinf(cost[:, [1, 4, 7]]).all()     # no-ops are never planned
    for a in (0, 2, 5, 6):                                   # the cost of a move = the plan's steps after it
        probe = ArmReachBatch(8, core.s, core.g, seed=0)
        probe.q, probe.target = core.q.copy(), core.target.copy()
        probe.q[:, a // 3] += (a % 3 - 1) * core.s.dtheta
        inside = (probe.q >= probe.lo).all(1) & (probe.q <= probe.hi).all(1)
        after, _ = ArmPlanner(PLAN).plan(probe)
        assert np.array_equal(cost[inside, a], after[inside].astype(np.float32)), a
    p = cost_labels(np.array([[2.0, 3.0, np.inf, 2.0]]), temperature=1.0)
    assert np.allclose(p, np.array([[1, np.exp(-1), 0, 1]]) / (2 + np.exp(-1)))
    logits = torch.zeros(1, 4, requires_grad=True)
    soft_loss(logits, torch.from_numpy(p)).backward()
    assert logits.grad[0, 0] < 0 < logits.grad[0, 1] < logits.grad[0, 2]      # descent: mass to the cheapest, most off the excluded


def test_privileged_state_holds_the_end_effectors_and_the_target():
    core = _core(n=4, seed=6)
    planner = ArmPlanner(PLAN)
    planner.attach_core(core)
    s = planner.privileged_state()
    ee = end_effectors(core.q, core.g)
    assert s.shape == (4, ArmPlanner.privileged_size)
    assert np.allclose(s[:, :4], ee.reshape(4, 4)) and np.allclose(s[:, 4:6], core.target)
    near = np.linalg.norm(s[:, 6:8], axis=1)
    assert np.allclose(near, np.linalg.norm(ee - core.target[:, None], axis=-1).min(1), atol=1e-6)


def test_lowest_credit_costs_never_step_farther():
    core = _core(n=16, seed=8)                                 # the seed's sign reward and its "sum < -1 ends" rule
    planner = ArmPlanner(PLAN)
    planner.attach_core(core)
    _, cost = planner.costs(lowest_credit=True)
    d = planner._one_step_distance(core, np.arange(16))
    now = np.linalg.norm(end_effectors(core.q, core.g) - core.target[:, None], axis=-1).min(1)
    farther = d > now[:, None] + 1e-6
    assert np.isfinite(cost).any(1).all() and not (np.isfinite(cost) & farther).any()
    _, cost_now = planner.costs()                              # credit 1 at the start: a farther move may be planned
    assert (np.isfinite(cost_now) | ~np.isfinite(cost)).all()  # whatever credit 0 plans, credit 1 plans too


def test_monotone_costs_are_a_plan_that_never_steps_farther_and_arrives_in_its_steps():
    # the labels of algo.monotone: followed with any choice inside the optimal sets, the sum of the
    # seed's sign reward never falls and the goal is reached in the planned steps
    core = _core(n=24, seed=4)
    planner = ArmPlanner(PLAN)
    planner.attach_core(core)
    planner.costs(monotone=True)
    lattice = planner.monotone
    steps = lattice.plan(lattice.update(core.q, core.target))[0]
    has = steps < FAR
    assert has.sum() >= 12
    for i in np.flatnonzero(has)[:2]:
        assert steps[i] == _brute_force_steps(core, i, credit_rule=False, monotone=True)
    rng = np.random.default_rng(0)
    arrived, ret = np.full(24, -1), np.zeros(24)
    for t in range(int(steps[has].max())):
        optimal, _ = planner.costs(monotone=True)
        _, reward, _, _, info = core.step(np.array([rng.choice(np.flatnonzero(o)) for o in optimal]))
        ret += np.where(arrived < 0, reward, 0)
        arrived[info["success"] & (arrived < 0)] = t + 1
    # within the planned steps (the sweeps' values are feasible path lengths, at most a step or two long
    # where the rounds stop early), and no farther step: the sum of the sign reward never falls
    assert (arrived[has] > 0).all() and (arrived[has] <= steps[has]).all() and (ret[has] >= 0).all()
    assert (arrived[has] == steps[has]).mean() > 0.9


def test_monotone_costs_plan_the_credit_field_only_where_no_monotone_path_is_left():
    # the credit field is the costly one (three levels); the monotone labels need it only where the
    # monotone plan has no path, and there they are the costs of a planner that plans every env
    core = _core(n=24, seed=4)
    planner, full = ArmPlanner(PLAN), ArmPlanner(PLAN)
    planner.attach_core(core)
    full.attach_core(core)
    rng = np.random.default_rng(1)
    needed = np.zeros(24, bool)
    for t in range(6):
        optimal, cost = planner.costs(monotone=True)
        has = planner.monotone.plan(planner.monotone.update(core.q, core.target))[0] < FAR
        _, cost_credit = full.costs()
        assert np.array_equal(cost[~has], cost_credit[~has])
        needed |= ~has
        core.step(np.where(rng.random(24) < 0.5, rng.integers(0, 9, 24),
                           np.array([rng.choice(np.flatnonzero(o)) for o in optimal])))
    planned = np.isfinite(planner.lattice.target).all(1)        # envs whose credit field was ever computed
    assert needed.any() and (planned == needed).all()


def test_noise_augmentation_adds_the_set_grey_levels_and_stays_uint8():
    from uwrl.algos.augment import add_noise

    g = torch.Generator().manual_seed(0)
    grey = add_noise(torch.full((4, 1, 84, 84), 128, dtype=torch.uint8), 20.0, g)
    diff = grey.float() - 128
    assert grey.dtype == torch.uint8 and abs(diff.mean().item()) < 0.5 and 19.5 < diff.std().item() < 20.5
    black = add_noise(torch.zeros(4, 1, 84, 84, dtype=torch.uint8), 20.0, g)
    assert black.min().item() == 0 and 7.0 < black.float().mean().item() < 9.0     # E[max(0, N(0, 20))] = 7.98
    with pytest.raises(ValueError, match="uint8"):
        add_noise(torch.zeros(2, 3), 1.0)


def test_noise_augmentation_of_a_float_observation_is_refused():
    from tests.conftest import compose_cfg
    from uwrl.build import make_algo, make_env

    cfg = compose_cfg(["exp=arm_distill_a", "task.observation=state", "algo.network=mlp", "algo.aux_weight=0",
                       "algo.augment=noise", "trainer.num_envs=2"])
    with pytest.raises(ValueError, match="algo.augment=none"):
        make_algo(cfg, make_env(cfg, 2, seed=0))


@pytest.mark.slow
def test_following_the_labels_exactly_lowest_credit_cycles_and_monotone_arrives():
    # the figures of docs/results.md "Arm students on monotone labels": no student, each step takes the
    # first action of the labels' optimal set, 300 starts of agent A under the seed's sign-reward rule
    def follow(plan):
        core = _core(n=300, seed=777)
        planner = ArmPlanner(PLAN)
        planner.attach_core(core)
        done, success = np.zeros(300, bool), np.zeros(300, bool)
        for _ in range(core.s.max_steps):
            optimal, _ = planner.costs(**plan)
            _, _, term, trunc, info = core.step(optimal.argmax(1))
            success |= info["success"] & ~done
            done |= term | trunc
        return success.mean()

    lowest, monotone, credit = follow({"lowest_credit": True}), follow({"monotone": True}), follow({})
    assert lowest < 0.92 and monotone >= 0.95 and abs(monotone - credit) <= 0.02, (lowest, monotone, credit)
