"""algo.init_from: a DQN starts from a DAgger student's (or another DQN's) trained network. The
loaded weights are the source's, the Q-network computes the source's function (frame widening,
head -> dueling), the target network starts equal, and a source that does not fit is a one-line
error naming the difference."""
import json

import pytest
import torch
from omegaconf import OmegaConf

from tests.conftest import compose_cfg
from uwrl.algos.init_from import InitFromError, init_from
from uwrl.algos.networks import build_q_network

DQN_ARM_CNN = ["exp=arm_dqn_a", "algo.network=arm_cnn", "algo.bf16=false", "algo.channels_last=false",
               "algo.buffer_size=100", "threads=1"]


def _fake_run(root, name, state, algo_cfg, frames=500):
    """A finished run directory as make train leaves it: config.yaml, metrics.json, checkpoints/last.pt."""
    run = root / name / "2026-01-01_00-00-00"
    (run / "checkpoints").mkdir(parents=True)
    (run / "config.yaml").write_text(OmegaConf.to_yaml({"algo": algo_cfg}))
    (run / "metrics.json").write_text(json.dumps({"eval/success_rate": 0.5, "frames": frames}))
    torch.save({"algo": state, "frames": frames, "format": "uwrl-checkpoint-1"}, run / "checkpoints" / "last.pt")
    return run


def _student(n_actions=9, frames=1, hidden=512, seed=0):
    torch.manual_seed(seed)
    return build_q_network("arm_cnn", (frames, 84, 84), n_actions, dueling=False, hidden=hidden)


def _dqn(overrides):
    from uwrl.build import make_algo, make_env

    cfg = compose_cfg([*DQN_ARM_CNN, *overrides])
    env = make_env(cfg, 1, seed=0)
    return cfg, make_algo(cfg, env), env


def test_a_dagger_student_initialises_dqn_and_q_is_the_students_output(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    student = _student()
    _fake_run(tmp_path / "outputs", "arm_distill_a", {"net": student.state_dict()},
              {"name": "dagger", "network": "arm_cnn", "hidden": 512, "frames": 1})
    cfg, algo, env = _dqn(["algo.dueling=false", "algo.init_from=latest:arm_distill_a"])
    info = init_from(cfg, algo, tmp_path)
    q = algo.qnet.state_dict()
    s = student.state_dict()
    for k in s:                                   # every layer after the first: the student's values
        if k != "torso.net.0.weight":
            assert torch.equal(q[k], s[k]), k
    w = q["torso.net.0.weight"]                   # (16, 4 frames + 2 coordinates, 4, 4)
    assert w.shape[1] == 6
    assert torch.equal(w[:, 3], s["torso.net.0.weight"][:, 0])          # the newest frame
    assert torch.equal(w[:, 4:], s["torso.net.0.weight"][:, 1:])        # the coordinate planes
    assert not w[:, :3].any()                                           # the older frames: zero
    obs = torch.randint(0, 256, (5, 4, 84, 84), dtype=torch.uint8)
    with torch.no_grad():
        assert torch.allclose(algo.qnet(obs), student(obs[:, -1:]), atol=1e-5)
    target = dict(algo.loss.target_value_network_params.flatten_keys(".").items())
    online = dict(algo.loss.value_network_params.flatten_keys(".").items())
    assert all(torch.equal(target[k], online[k]) for k in online)       # the target starts equal
    assert any(torch.equal(v, s["head.2.weight"]) for v in online.values())   # the loss sees the loaded net
    assert json.loads((tmp_path / "init_from.json").read_text())["frames"] == 500 == info["frames"]


def test_a_student_into_a_dueling_q_keeps_its_greedy_action(tmp_path):
    student = _student(frames=4)
    run = _fake_run(tmp_path, "arm_distill_a", {"net": student.state_dict()}, {"name": "dagger", "network": "arm_cnn"})
    cfg, algo, _ = _dqn(["algo.dueling=true", f"algo.init_from={run}"])
    init_from(cfg, algo)
    obs = torch.randint(0, 256, (6, 4, 84, 84), dtype=torch.uint8)
    with torch.no_grad():
        q, logits = algo.qnet(obs), student(obs)
    assert torch.allclose(q, logits - logits.mean(-1, keepdim=True), atol=1e-5)


def test_a_dqn_run_initialises_dqn_exactly(tmp_path):
    cfg, source, _ = _dqn(["algo.dueling=true"])
    run = _fake_run(tmp_path, "arm_dqn_a", source.state_dict(), {"name": "dqn", "network": "arm_cnn", "dueling": True})
    torch.manual_seed(123)
    cfg, algo, _ = _dqn(["algo.dueling=true", f"algo.init_from={run}"])
    assert not torch.equal(algo.qnet.state_dict()["adv.2.weight"], source.qnet.state_dict()["adv.2.weight"])
    init_from(cfg, algo)
    for k, v in source.qnet.state_dict().items():
        assert torch.equal(algo.qnet.state_dict()[k], v), k


def test_an_arm_student_initialises_a_dqn_of_its_head_width_with_its_greedy_actions(tmp_path):
    """arm_distill_a's student as the experiment builds it (arm_cnn_s4, a 256-wide head, the newest
    frame only) into arm_dqn_a's dueling DQN with algo.hidden=256: the same greedy action on frames
    of the task."""
    from uwrl.build import make_algo, make_env

    scfg = compose_cfg(["exp=arm_distill_a", "algo.buffer_size=100", "threads=1"])
    torch.manual_seed(3)
    senv = make_env(scfg, 4, seed=0)
    student = make_algo(scfg, senv)
    rng = torch.Generator().manual_seed(0)
    frames = []
    for _ in range(3):                   # frames of the task along random moves
        obs, *_ = senv.core.step(torch.randint(0, 9, (4,), generator=rng).numpy())
        frames.append(torch.as_tensor(obs).clone())
    obs = torch.cat(frames)
    labels = torch.arange(12) % 9        # fitted to other actions on other frames, as a trained student is
    opt = torch.optim.Adam(student.net.parameters(), lr=1e-3)
    for _ in range(100):
        opt.zero_grad()
        torch.nn.functional.cross_entropy(student.net(student.student_input(obs)), labels).backward()
        opt.step()
    algo_cfg = OmegaConf.to_container(scfg.algo, resolve=True)
    assert algo_cfg["hidden"] == 256 and algo_cfg["frames"] == 1
    run = _fake_run(tmp_path, "arm_distill_a", student.state_dict(), algo_cfg)
    cfg, algo, _ = _dqn(["algo.network=arm_cnn_s4", "algo.hidden=256", "algo.dueling=true",
                         f"algo.init_from={run}"])
    init_from(cfg, algo)
    want, _ = student.act_greedy(obs)
    got, q = algo.act_greedy(obs)
    assert torch.equal(got, want) and len(set(want.tolist())) >= 5
    assert q.shape == (12, 9)


@pytest.mark.parametrize("student, algo_cfg, overrides, words", [
    (dict(n_actions=5), {"name": "dagger", "network": "arm_cnn"}, ["algo.dueling=false"], "action count differs"),
    (dict(hidden=256), {"name": "dagger", "network": "arm_cnn"}, ["algo.dueling=false"], "fix: algo.hidden=256"),
    (dict(), {"name": "dagger", "network": "arm_cnn"}, ["algo.dueling=false", "task.image_size=64"], "observation differs"),
    (dict(), {"name": "dagger", "network": "arm_cnn_s4"}, ["algo.dueling=false"], "fix: algo.network=arm_cnn_s4"),
])
def test_a_source_that_does_not_fit_is_a_one_line_error(tmp_path, student, algo_cfg, overrides, words):
    run = _fake_run(tmp_path, "arm_distill_a", {"net": _student(**student).state_dict()}, algo_cfg)
    cfg, algo, _ = _dqn([*overrides, f"algo.init_from={run}"])
    with pytest.raises(InitFromError, match=words) as e:
        init_from(cfg, algo)
    assert "\n" not in str(e.value) and "(fix: " in str(e.value)


def test_a_run_without_a_checkpoint_or_an_experiment_without_runs_says_so(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg, algo, _ = _dqn([f"algo.init_from={tmp_path}"])
    with pytest.raises(InitFromError, match="no checkpoint at"):
        init_from(cfg, algo)
    cfg, algo, _ = _dqn(["algo.init_from=latest:arm_distill_b"])
    with pytest.raises(InitFromError, match="fix: make train EXP=arm_distill_b"):
        init_from(cfg, algo)


def test_an_actor_critic_run_initialises_ppo_and_another_width_is_refused(tmp_path):
    from uwrl.build import make_algo, make_env

    cfg = compose_cfg(["exp=auv_waypoint_ppo", "threads=1"])
    source = make_algo(cfg, make_env(cfg, 1, seed=0))
    run = _fake_run(tmp_path, "auv_waypoint_ppo", source.state_dict(), {"name": "ppo"})
    torch.manual_seed(7)
    cfg = compose_cfg(["exp=auv_waypoint_ppo", "threads=1", f"algo.init_from={run}"])
    algo = make_algo(cfg, make_env(cfg, 1, seed=0))
    first = next(iter(source.actor.state_dict()))
    assert not torch.equal(algo.actor.state_dict()[first], source.actor.state_dict()[first])
    init_from(cfg, algo)
    for mine, theirs in ((algo.actor, source.actor), (algo.value, source.value)):
        for k, v in theirs.state_dict().items():
            assert torch.equal(mine.state_dict()[k], v), k
    cfg = compose_cfg(["exp=auv_waypoint_ppo", "threads=1", "algo.hidden=[32,32]", f"algo.init_from={run}"])
    with pytest.raises(InitFromError, match="algo.hidden"):
        init_from(cfg, make_algo(cfg, make_env(cfg, 1, seed=0)))
