"""DQN's sample-efficiency settings: n-step returns (algo.n_step), DrQ's random shift
(algo.augment=shift), the networks' device (device=auto|cpu|cuda), and the arm_dqn_plus
experiments' task settings (the seed rows')."""
import numpy as np
import pytest
import torch
import torch.nn.functional as F
from tensordict import TensorDict
from torch import nn
from torchrl.data import Categorical
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss

from conftest import compose_cfg
from uwrl.algos.augment import random_shift
from uwrl.algos.replay import NStepReturns
from uwrl.device import resolve_device


def sequence(rewards, terminated, truncated, obs=None):
    """One env's steps [1, T]: observation t is ``obs[t]`` (default t), the next one t + 100."""
    t = len(rewards)
    o = torch.tensor(obs if obs is not None else range(t), dtype=torch.float32).view(1, t, 1)
    term = torch.tensor(terminated).view(1, t, 1)
    trunc = torch.tensor(truncated).view(1, t, 1)
    return TensorDict({"o": o, "action": torch.zeros(1, t, dtype=torch.long),
                       "next": {"o": o + 100, "reward": torch.tensor(rewards, dtype=torch.float32).view(1, t, 1),
                                "terminated": term, "truncated": trunc, "done": term | trunc}}, batch_size=[1, t])


def dqn_targets(transitions, gamma):
    """DQN's TD targets for ``transitions`` through TorchRL's DQNLoss, with Q(o, a) = o for both
    actions (a bias-free linear layer of ones), so the target's bootstrap is the next observation.
    The loss leaves (Q - target)^2 per sample; the targets here lie above Q."""
    net = nn.Linear(1, 2, bias=False)
    nn.init.ones_(net.weight)
    actor = QValueActor(net, in_keys=["o"], spec=Categorical(2))
    loss = DQNLoss(actor, loss_function="l2", delay_value=True, double_dqn=False, action_space=Categorical(2))
    loss.make_value_estimator(gamma=gamma)
    td = transitions.clone()
    loss(td)
    pred = td["o"][:, 0]                               # Q(o, a) = o
    return pred + td["td_error"][:, 0].sqrt()


def test_three_step_return_bootstraps_with_gamma_cubed():
    """From step 0: r = 1, 2, 4, then the observation after step 2 (Q = 102): 1 + 0.9*2 + 0.81*4 + 0.729*102."""
    out = NStepReturns(3, 0.9, "o")(sequence([1.0, 2.0, 4.0, 8.0, 16.0], [False] * 5, [False] * 5))
    assert out.shape == (3,)                           # steps 3, 4 wait for the next batch
    assert out["steps_to_next_obs"][:, 0].tolist() == [3, 3, 3]
    assert out["next", "o"][:, 0].tolist() == [102.0, 103.0, 104.0]
    assert np.allclose(out["next", "reward"][:, 0], [1 + 1.8 + 3.24, 2 + 3.6 + 6.48, 4 + 7.2 + 12.96])
    target = dqn_targets(out, 0.9)
    assert np.allclose(target, [1 + 0.9 * 2 + 0.81 * 4 + 0.729 * 102, 2 + 0.9 * 4 + 0.81 * 8 + 0.729 * 103,
                                4 + 0.9 * 8 + 0.81 * 16 + 0.729 * 104], rtol=1e-5)


def test_n_step_stops_at_termination_and_bootstraps_truncation():
    """Episode 1 terminates at step 1, episode 2 is cut by the time limit at step 3."""
    seq = sequence([1.0, 2.0, 4.0, 8.0, 0.0, 0.0], [False, True, False, False, False, False],
                   [False, False, False, True, False, False])
    out = NStepReturns(3, 0.5, "o")(seq)
    assert out.shape == (4,)
    assert out["steps_to_next_obs"][:, 0].tolist() == [2, 1, 2, 1]
    assert out["next", "o"][:, 0].tolist() == [101.0, 101.0, 103.0, 103.0]
    assert out["next", "terminated"][:, 0].tolist() == [True, True, False, False]
    assert out["next", "truncated"][:, 0].tolist() == [False, False, True, True]
    target = dqn_targets(out, 0.5)
    # terminated: the rewards only; truncated: bootstrapped from the last observation (Q = 103) with 0.5^k
    assert np.allclose(target, [1 + 0.5 * 2, 2, 4 + 0.5 * 8 + 0.25 * 103, 8 + 0.5 * 103], rtol=1e-5)


def test_n_step_windows_span_collector_batches():
    """The same steps in batches of 2 give the transitions of one batch of 6."""
    r, term, trunc = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0], [False, False, True, False, False, False], [False] * 6
    whole = NStepReturns(3, 0.9, "o")(sequence(r, term, trunc))
    split, parts = NStepReturns(3, 0.9, "o"), []
    for i in (0, 2, 4):
        out = split(sequence(r[i:i + 2], term[i:i + 2], trunc[i:i + 2], obs=range(i, i + 2)))
        if out is not None:
            parts.append(out)
    joined = torch.cat(parts)
    for key in ("o", ("next", "o"), ("next", "reward"), "steps_to_next_obs", ("next", "terminated")):
        assert torch.equal(joined[key], whole[key]), key


def test_random_shift_moves_each_sample_by_at_most_pad_with_replicated_borders():
    pad, b, h, w = 4, 64, 84, 84
    x = (torch.arange(h * w, dtype=torch.float32).view(1, 1, h, w) * torch.tensor([1.0, -1.0]).view(1, 2, 1, 1)).expand(b, 2, h, w)
    g = torch.Generator().manual_seed(0)
    out = random_shift(x, pad, g)
    assert out.shape == x.shape and out.dtype == x.dtype
    centre = out[:, 0, h // 2, w // 2].long()
    dy, dx = centre // w - h // 2, centre % w - w // 2
    assert dy.abs().max() <= pad and dx.abs().max() <= pad
    assert len(set(zip(dy.tolist(), dx.tolist()))) > 10          # one shift per sample, not one per batch
    padded = F.pad(x, (pad,) * 4, mode="replicate")              # DrQ's definition: pad, then crop
    for i in range(b):
        y0, x0 = pad + int(dy[i]), pad + int(dx[i])
        assert torch.equal(out[i], padded[i, :, y0:y0 + h, x0:x0 + w])
    frames = torch.randint(0, 256, (8, 4, h, w), dtype=torch.uint8)
    shifted = random_shift(frames, pad, g)
    assert shifted.dtype == torch.uint8 and shifted.shape == frames.shape


def _dqn(overrides):
    from uwrl.build import make_algo, make_env

    cfg = compose_cfg(["exp=arm_dqn_a", "threads=1", "algo.bf16=false", "algo.channels_last=false",
                       "algo.network=arm_cnn_s4", "algo.buffer_size=64", "algo.batch_size=8", *overrides])
    env = make_env(cfg, 2, seed=0)
    return env, make_algo(cfg, env)


def test_shift_is_off_by_default_and_leaves_the_buffer_alone():
    torch.manual_seed(0)
    env, algo = _dqn([])
    assert algo.cfg.augment == "none" and algo.shift is None and algo.nstep is None
    env, algo = _dqn(["algo.augment=shift", "algo.n_step=3"])
    batch = env.rollout(8, auto_reset=True, break_when_any_done=False)      # [2 envs, 8 steps]
    algo.observe(batch)
    stored = algo.buffer.storage._storage[algo.obs_key].clone()
    out = algo.update()
    assert np.isfinite(out["train/loss"])
    assert torch.equal(algo.buffer.storage._storage[algo.obs_key], stored)  # the learner's copy is shifted, not the buffer


def test_device_auto_is_the_cpu_without_a_gpu_and_cuda_is_a_one_line_error():
    if torch.cuda.is_available():
        assert resolve_device("auto").type == "cuda"
        return
    assert resolve_device("auto") == torch.device("cpu")
    with pytest.raises(ValueError, match=r"device=cuda.*no CUDA GPU.*fix: device=cpu") as e:
        resolve_device("cuda")
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="device must be auto, cpu, cuda"):
        resolve_device("gpu")
    _, algo = _dqn(["device=auto"])
    assert algo.device == torch.device("cpu") and next(algo.qnet.parameters()).device.type == "cpu"


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
def test_dqn_learns_on_the_gpu_from_cpu_batches():
    env, algo = _dqn(["device=cuda", "algo.augment=shift", "algo.n_step=3"])
    assert next(algo.qnet.parameters()).is_cuda
    algo.observe(env.rollout(8, auto_reset=True, break_when_any_done=False))
    assert np.isfinite(algo.update()["train/loss"])
    actions, q = algo.act_greedy(env.reset()[algo.obs_key])
    assert actions.device.type == "cpu" and q.shape[-1] == 9


@pytest.mark.parametrize("v", ["a", "b", "c"])
def test_plus_experiments_keep_the_seed_rows_task(v):
    plus, seed = compose_cfg([f"exp=arm_dqn_plus_{v}"]), compose_cfg([f"exp=arm_dqn_{v}"])
    assert plus.task == seed.task
    assert plus.algo.n_step > 1 and plus.algo.augment == "shift" and not plus.algo.bf16


def test_early_end_off_lets_an_episode_run_past_a_summed_reward_below_minus_one():
    from uwrl.envs.arm_reach import ArmReachBatch, ArmReachSettings
    from uwrl.sim.arm2d import forward_kinematics

    on = ArmReachBatch(1, ArmReachSettings(), seed=5)
    off = ArmReachBatch(1, ArmReachSettings(early_end=False), seed=5)
    on.reset(), off.reset()
    for step in range(100):             # the same moves in both: the one that retreats most (reward -1)
        tries = [np.clip(on.q + on.moves[a], on.lo, on.hi) for a in range(9)]
        a = np.array([int(np.argmax([on._distance(joints=forward_kinematics(q, on.g))[0] for q in tries]))])
        _, _, term_on, _, info = on.step(a)
        _, _, term_off, _, _ = off.step(a)
        if term_on[0]:
            break
    assert term_on[0] and not info["success"][0] and on.ret[0] < -1   # ended by the rule
    assert not term_off[0] and off.ret[0] < -1                          # not without it


@pytest.mark.parametrize("warmup, random_frames", [("random", 64), ("policy", 0)])
def test_warmup_policy_collects_the_first_frames_with_the_policy_not_uniform_actions(warmup, random_frames, monkeypatch,
                                                                                    tmp_path):
    """algo.warmup=policy (a pre-trained start): the collector gets no frames of uniform random actions."""
    import uwrl.train.offpolicy as offpolicy
    from uwrl.train.run import Run

    seen = {}

    class Stop(Exception):
        pass

    def collector(cfg, env, policy, total, frames, init_random_frames=0, **kw):
        seen["random"], seen["policy"] = init_random_frames, policy
        raise Stop

    monkeypatch.setattr(offpolicy, "make_collector", collector)
    cfg = compose_cfg(["exp=arm_dqn_a_state", "threads=1", "logger.progress=false", "algo.learning_starts=64",
                       f"algo.warmup={warmup}", "algo.buffer_size=100"])
    trainer = offpolicy.OffPolicyTrainer(cfg, Run(tmp_path, cfg), None)
    trainer.setup()
    with pytest.raises(Stop):
        next(trainer.collect())
    trainer.run.close()
    assert seen["random"] == random_frames and seen["policy"] is trainer.algo.policy
