"""A2C / PPO and the on-policy trainer: mean-action evaluation, the curriculum in the loop,
resume, trajectory metrics, and (slow) that PPO actually learns the waypoint task."""
import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from conftest import compose_cfg
from uwrl.build import make_algo, make_env
from uwrl.cli.common import CONF_DIR
from uwrl.train.evaluate import run_episodes


def _cfg(exp="auv_waypoint_ppo", extra=()):
    return compose_cfg([f"exp={exp}", "threads=1", *extra])


@pytest.mark.parametrize("exp, dist", [("auv_waypoint_ppo", "tanh_normal"), ("auv_waypoint_a2c", "normal")])
def test_policy_is_sized_from_specs_and_acts_inside_the_bounds(exp, dist):
    cfg = _cfg(exp, ["algo.init_log_std=1.0"])        # wide: many samples fall outside [-1, 1]
    env = make_env(cfg, 64, seed=0)
    algo = make_algo(cfg, env)
    assert cfg.algo.distribution == dist
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with set_exploration_type(ExplorationType.RANDOM):   # as the collector samples
        td = algo.policy(env.reset())
    a = td["action"]
    assert a.shape == (64, 5) and a.abs().max() <= 1.0 and a.std() > 0.3     # what the env gets
    logp = [v for k, v in td.items() if "log_prob" in str(k)]
    assert logp and all(torch.isfinite(v).all() for v in logp)
    if dist == "normal":                # the loss sees the Gaussian sample, the env its clip
        raw = td["raw_action"]
        assert raw.abs().max() > 1.0 and torch.equal(a, raw.clamp(-1, 1))
    obs = td["observation"]
    m1, _ = algo.act_mean(obs)
    m2, _ = algo.act_mean(obs)
    assert torch.equal(m1, m2) and m1.abs().max() <= 1.0          # deterministic, inside
    loc = algo.actor.module[0].module(obs)[0]
    expect = torch.tanh(loc) if dist == "tanh_normal" else loc.clamp(-1, 1)
    assert torch.allclose(m1, expect, atol=1e-6)                  # bounds are [-1, 1]


def test_trajectory_metrics_match_a_hand_computation():
    """Zero thrust toward a waypoint 5 cm ahead: it is inside both radii after the first step,
    and the path length is what the positions say."""
    cfg = _cfg(extra=["task.waypoint_mode=fixed", "task.waypoint=[0.05,0.0,0.0]", "task.max_steps=20"])
    zero = lambda obs: (torch.zeros(obs.shape[0], 5), None)  # noqa: E731
    m = run_episodes(cfg, zero, 3, "test", keep=1)
    met, ep = m["metrics"], m["episodes"][0]
    assert met["time_to_10cm"] == pytest.approx(0.1) and met["arrived_10cm_rate"] == 1.0
    pos = np.array([p[:3] for p in ep["pose"]], np.float64)
    assert met["path_length"] == pytest.approx(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum(), rel=1e-5)
    assert met["final_distance"] == pytest.approx(np.linalg.norm(ep["pose"][-1][7:10] - pos[-1]), rel=1e-5)
    assert met["mean_length"] == 20 and met["success_rate"] == 1.0


def test_curriculum_advances_in_the_loop_and_survives_resume(train_tiny):
    stages = "[64,64,64,64,64,64,64]"
    _, d = train_tiny("auv_waypoint_ppo", extra=[f"trainer.curriculum.stage_frames={stages}", "trainer.total_frames=192"])
    h = json.loads((d / "history.json").read_text())
    seen = [(r["frames"], r["train/stage"], r["train/stage_beta"]) for r in h if "train/stage" in r]
    assert seen[-1][1] == 3.0 and seen[-1][2] == 1.00            # 192 frames / 64 = stage index 3: beta 1.00 m
    assert all(b2 <= b1 for (_, _, b1), (_, _, b2) in zip(seen, seen[1:]))
    train_tiny("auv_waypoint_ppo", extra=[f"trainer.curriculum.stage_frames={stages}",
                                          "trainer.total_frames=384", f"resume={d}"])
    h2 = json.loads((d / "history.json").read_text())    # the run continues in its own directory
    last = [r for r in h2 if "train/stage" in r][-1]
    assert last["frames"] >= 384 and last["train/stage"] == 6.0 and last["train/stage_beta"] == 0.10  # past the seed: 10 cm


def test_an_algorithm_with_the_wrong_trainer_fails_in_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "uwrl.cli.train", "sim=fossen", "task=underwater_waypoint", "algo=ppo", "trainer=offpolicy",
                        "logger.progress=false", f"hydra.run.dir={tmp_path}"], cwd=CONF_DIR.parent,
                       capture_output=True, text=True, timeout=120)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and "Warning" not in ln and "return super" not in ln]
    assert r.returncode != 0 and len(lines) == 1 and "trainer=onpolicy" in lines[0], r.stderr[-800:]


@pytest.mark.slow
def test_ppo_learns_to_approach_the_seed_waypoint(train_tiny):
    """300 k frames without curriculum, at the best trial of the 16-trial search (docs/scaling.md:
    lr 2.54e-3, clip 0.297, minibatch 1024): the mean action ends well closer to (2, 2, 0) than
    the 2.83 m it started from, on random test waypoints too."""
    final, _ = train_tiny("auv_waypoint_ppo", extra=[
        "trainer.total_frames=300000", "trainer.num_envs=64", "trainer.frames_per_batch=8192",
        "algo.minibatch_size=1024", "algo.lr=0.00254", "algo.clip_epsilon=0.297",
        "trainer.curriculum.enabled=false", "trainer.eval_every_frames=100000",
        "trainer.final_eval_episodes=100", "task.beta=0.5", "task.beta_max=3.0"])
    assert final["scenario/seed_test/final_distance"] < 1.0
    assert final["eval/final_distance"] < 1.2


def test_policy_search_follows_the_seed_update_rule_by_hand():
    """Two steps of z <- beta z + grad log mu, theta <- theta + alpha r z, checked against
    autograd on each env separately; an ended episode clears its trace."""
    import copy

    from tensordict import TensorDict

    cfg = _cfg("auv_waypoint_policy_search", ["algo.lr=0.01", "algo.trace_decay=0.5", "algo.sigma=0.4"])
    env = make_env(cfg, 2, seed=0)
    algo = make_algo(cfg, env)
    g = torch.Generator().manual_seed(0)
    obs, u = torch.randn(2, 2, 12, generator=g), torch.randn(2, 2, 5, generator=g)
    r = torch.tensor([[1.0, -2.0], [0.5, 3.0]])
    done = torch.tensor([[True, False], [False, False]])
    batch = TensorDict({"observation": obs, "pre_squash": u, "action": torch.tanh(u),
                        "next": {"reward": r[..., None], "done": done[..., None]}}, batch_size=[2, 2])
    theta = torch.nn.utils.parameters_to_vector(algo.net.parameters()).detach().clone()

    ref = copy.deepcopy(algo.net)                 # the reference computation works on a copy

    def grad_log_mu(th, s, uu):
        torch.nn.utils.vector_to_parameters(th, ref.parameters())
        logp = -0.5 * (((uu - ref(s)) / 0.4) ** 2).sum()
        return torch.cat([x.reshape(-1) for x in torch.autograd.grad(logp, list(ref.parameters()))])

    z = torch.zeros(2, theta.numel())
    th = theta.clone()
    for t in range(2):
        gs = torch.stack([grad_log_mu(th, obs[i, t], u[i, t]) for i in range(2)])
        z = 0.5 * z + gs
        th = th + 0.01 * (r[:, t, None] * z).mean(0)
        z[done[:, t]] = 0
    algo.learn(batch)
    got = torch.nn.utils.parameters_to_vector(algo.net.parameters())
    assert torch.allclose(got, th, atol=1e-6) and not torch.allclose(got, theta)
    assert torch.allclose(algo.trace[0], z[0]) and algo.trace[0].abs().sum() > 0   # env 0's trace restarted at t=0


def test_bound_exit_truncates_when_asked():
    from uwrl.envs.underwater_waypoint import WaypointBatch, WaypointSettings

    for mode, term in (("terminate", True), ("truncate", False)):
        core = WaypointBatch(1, WaypointSettings(waypoint_mode="fixed", waypoint=(2.0, 2.0, 0.0), bound=3.0, bound_exit=mode))
        core.reset(start=(-1.5, -1.5, 0.0, 0.0, 0.0, 0.0))     # 4.9 m from the waypoint: out on the first step
        _, _, te, tr, _ = core.step(np.zeros((1, 5)))
        assert bool(te[0]) is term and bool(tr[0]) is not term


def test_waypoint_run_records_path_thrusters_state_and_replays(train_tiny, tmp_path):
    import os
    import shutil

    from uwrl.recording import RunReader
    from uwrl.recording.replay import write_episode_rrd

    _, d = train_tiny("auv_waypoint_ppo", extra=["logger.train_episode_fraction=1.0"])
    reader = RunReader(d / "run.mcap")
    ev = [e for e in reader.episodes() if e["kind"] == "eval"][0]
    ep = reader.episode(ev["episode"])
    t = ev["n_steps"]
    assert ep["action"].shape == (t, 5) and np.abs(ep["action"]).max() <= 1      # thruster commands
    assert ep["extra/state"].shape == (t, 12)                                     # the 12-d state per step
    pos, wp = ep["/auv/position"], ep["/auv/waypoint"]
    assert pos.shape[0] == t + 1 and np.allclose(wp[:, :3], wp[0, :3])            # s_0..s_T; a fixed waypoint
    # the recorded state's goal displacement is the recorded waypoint minus the recorded position
    assert np.allclose(ep["extra/state"][:, :3], wp[:-1, :3] - pos[:-1, :3], atol=1e-4)
    counts = write_episode_rrd(d / "run.mcap", ev["episode"], tmp_path / "replay.rrd")
    assert counts["/world/auv/position/path"] == t + 1 and counts["/metrics/state/0"] == t
    assert counts["/metrics/action/4"] == t
    rerun = shutil.which("rerun") or os.path.join(os.path.dirname(sys.executable), "rerun")
    if os.path.exists(rerun):
        assert subprocess.run([rerun, "rrd", "verify", str(tmp_path / "replay.rrd")], capture_output=True).returncode == 0


def test_make_eval_of_a_ppo_run_reports_the_scenarios(train_tiny):
    from uwrl.train.evaluate_run import evaluate_run

    final, d = train_tiny("auv_waypoint_ppo")
    m = evaluate_run(d, episodes=4)
    assert m["eval/final_distance"] == pytest.approx(final["eval/final_distance"])   # same checkpoint, seeds
    assert m["scenario/seed_test/final_distance"] == pytest.approx(final["scenario/seed_test/final_distance"])
    assert (d / "eval" / "table.md").read_text().count("scenario/seed_test_current/") > 3


def test_ppo_on_a_depth_image_and_state_reads_both_and_its_actions_follow_the_image():
    """quad_ppo_depth's actor: algo.network's torso on the depth image joined with the state; the GAE
    pass over an [envs, time] batch runs; the mean action changes when only the image changes."""
    cfg = _cfg("quad_ppo_depth", ["sim.scene.length=6"])
    env = make_env(cfg, 2, seed=0)
    algo = make_algo(cfg, env)
    assert algo.in_keys == ["depth", "state"]
    with torch.no_grad():
        td = env.rollout(4, algo.policy, break_when_any_done=False)      # [envs, time], as the collector gives
        algo.gae(td)
    assert td["advantage"].shape == (2, 4, 1) and torch.isfinite(td["advantage"]).all()
    obs = {k: td[k][:, 0] for k in ("depth", "state")}
    a, _ = algo.act_mean(obs)
    assert a.shape == (2, 3) and a.abs().max() <= 1.0
    near = dict(obs, depth=torch.full_like(obs["depth"], 0.5))             # a wall 0.5 m ahead everywhere
    far = dict(obs, depth=torch.full_like(obs["depth"], 20.0))
    for net in (algo.actor, algo.value):                                  # untrained: make the output depend on inputs
        for m in net.modules():
            if isinstance(m, torch.nn.Linear):
                torch.nn.init.normal_(m.weight, std=0.3)
    assert not torch.allclose(algo.act_mean(near)[0], algo.act_mean(far)[0])
