"""Closed-loop vision control (issue 5): perception in the observation path, CtrlNet, the compact
replay buffer, the transmission-escape policy and the obstacle evaluation's metrics."""
import json

import gymnasium as gym
import numpy as np
import pytest
import torch
from tensordict import TensorDict

from conftest import TINY_OBSTACLE, compose_cfg, tiny_perception_checkpoint
from uwrl.algos.networks import CtrlNet, build_q_network
from uwrl.algos.replay import CompactReplay


# -- compact replay -------------------------------------------------------------------------------
def _batch(obs, nxt, action, reward, term, trunc):
    n, t = obs.shape[:2]
    return TensorDict({"depth": obs, "action": action,
                       "next": {"depth": nxt, "reward": reward[..., None], "terminated": term[..., None],
                                "truncated": trunc[..., None], "done": (term | trunc)[..., None]}}, batch_size=[n, t])


def _stream(n_envs, steps, done_at, rng, shape=(1, 6, 8)):
    """Per env a depth stream where obs[t+1] = next[t] except after a done (then a fresh reset frame)."""
    obs = torch.zeros(n_envs, steps, *shape)
    nxt = torch.zeros(n_envs, steps, *shape)
    term = torch.zeros(n_envs, steps, dtype=torch.bool)
    for e in range(n_envs):
        cur = torch.from_numpy(rng.uniform(0, 30, shape).astype(np.float32))
        for t in range(steps):
            obs[e, t] = cur
            nxt[e, t] = torch.from_numpy(rng.uniform(0, 30, shape).astype(np.float32))
            term[e, t] = t in done_at
            cur = torch.from_numpy(rng.uniform(0, 30, shape).astype(np.float32)) if term[e, t] else nxt[e, t]
    action = torch.arange(n_envs * steps).reshape(n_envs, steps)
    reward = action.float() / 10
    return obs, nxt, action, reward, term, torch.zeros_like(term)


def test_compact_replay_returns_every_transition_with_its_own_next_frame():
    rng = np.random.default_rng(0)
    obs, nxt, action, reward, term, trunc = _stream(2, 10, {4}, rng)
    buf = CompactReplay("depth", (1, 6, 8), torch.float32, 30.0, capacity=100, batch_size=64, n_envs=2)
    buf.extend(_batch(obs[:, :5], nxt[:, :5], action[:, :5], reward[:, :5], term[:, :5], trunc[:, :5]))
    buf.extend(_batch(obs[:, 5:], nxt[:, 5:], action[:, 5:], reward[:, 5:], term[:, 5:], trunc[:, 5:]))
    assert len(buf) == 20
    # each frame once: per env 1 + 10 frames, plus the reset frame after the done
    assert buf.writes == 2 * (1 + 10 + 1)
    s = buf.sample(500)
    k = s["action"].reshape(-1)
    e, t = k // 10, k % 10
    assert torch.allclose(s["depth"], obs[e, t], atol=0.5e-3)          # 16-bit millimetres
    assert torch.allclose(s["next", "depth"], nxt[e, t], atol=0.5e-3)  # the terminal frame, not the reset one
    assert torch.equal(s["next", "terminated"][:, 0], term[e, t])
    assert torch.allclose(s["next", "reward"][:, 0], reward[e, t])
    assert buf.frames.dtype == np.uint16


def test_compact_replay_never_samples_an_overwritten_frame_and_round_trips(tmp_path):
    rng = np.random.default_rng(1)
    obs, nxt, action, reward, term, trunc = _stream(1, 40, set(range(0, 40, 2)), rng)   # 2-step episodes
    buf = CompactReplay("depth", (1, 6, 8), torch.float32, 30.0, capacity=20, batch_size=8, n_envs=1, frame_margin=0.1)
    buf.extend(_batch(obs, nxt, action, reward, term, trunc))
    s = buf.sample(400)
    k = s["action"].reshape(-1)
    assert torch.allclose(s["depth"], obs[0, k], atol=0.5e-3) and torch.allclose(s["next", "depth"], nxt[0, k], atol=0.5e-3)
    buf.dumps(tmp_path / "buf")
    other = CompactReplay("depth", (1, 6, 8), torch.float32, 30.0, capacity=20, batch_size=8, n_envs=1, frame_margin=0.1)
    other.loads(tmp_path / "buf")
    assert len(other) == len(buf) and np.array_equal(other.frames, buf.frames)
    s2 = other.sample(100)
    k2 = s2["action"].reshape(-1)
    assert torch.allclose(s2["next", "depth"], nxt[0, k2], atol=0.5e-3)


def test_compact_replay_of_50k_depth_frames_is_a_quarter_of_a_tensordict_buffer():
    buf = CompactReplay("depth", (1, 128, 416), torch.float32, 30.0, capacity=50_000, batch_size=32, n_envs=1)
    plain = 50_000 * 2 * 128 * 416 * 4            # float32 obs and ("next", obs)
    assert buf.nbytes < plain / 3.5
    assert 5.0e9 < buf.nbytes < 6.5e9


# -- CtrlNet ---------------------------------------------------------------------------------------
def test_ctrlnet_is_four_convolutions_and_dueling_heads_sized_from_the_map():
    net = CtrlNet((1, 128, 416))
    convs = [m for m in net.modules() if isinstance(m, torch.nn.Conv2d)]
    assert len(convs) == 4 and not [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
    q = build_q_network("ctrlnet", (1, 128, 416), 10, dueling=True, obs_scale=1 / 30)
    x = torch.rand(3, 1, 128, 416) * 30
    out = q(x)
    assert out.shape == (3, 10)
    f = q.torso(x / 30)
    v, a = q.value(f), q.adv(f)
    assert torch.allclose(out, v + a - a.mean(-1, keepdim=True), atol=1e-5)
    assert torch.allclose(out.mean(-1, keepdim=True), v, atol=1e-5)      # mean A is removed: mean Q = V


# -- perception in the observation path --------------------------------------------------------------
@pytest.fixture
def geonet_ckpt(tmp_path):
    return tiny_perception_checkpoint("geonet", tmp_path)


def _obstacle_cfg(extra=()):
    return compose_cfg(["exp=d3qn_monodepth", *TINY_OBSTACLE, *extra])


def test_transform_gives_the_policy_scaled_predicted_depth_never_ground_truth(geonet_ckpt):
    from torchrl.envs.utils import check_env_specs

    from uwrl.build import make_env
    from uwrl.perception.builders import load_perception

    cfg = _obstacle_cfg([f"perception.checkpoint={geonet_ckpt}"])
    env = make_env(cfg, 2, seed=0)
    check_env_specs(env)
    td = env.reset()
    model = load_perception("geonet", geonet_ckpt)
    want = model(td["rgb"]).clamp(0, 30)
    assert torch.allclose(td["depth"], want, atol=1e-5)
    raw = env.core._depth                       # the simulator's depth went to depth_gt
    assert np.allclose(td["depth_gt"].numpy(), raw)
    assert not torch.allclose(td["depth"], td["depth_gt"])
    assert model.scale_factor == 2.5
    td = env.rand_step(td)
    assert torch.allclose(td["next", "depth"], model(td["next", "rgb"]).clamp(0, 30), atol=1e-5)


def test_gymnasium_wrapper_sees_the_same_map_as_the_transform(geonet_ckpt):
    import uwrl  # noqa: F401
    from uwrl.perception.builders import load_perception
    from uwrl.envs.perceived import PerceptionWrapper
    from uwrl.perception.observe import PerceptionObserver

    env = gym.make("uwrl/UnderwaterObstacle-v0", observation="both", sim={"camera": {"width": 128, "height": 96}})
    obs_model = PerceptionObserver(load_perception("geonet", geonet_ckpt), out_key="depth")
    wrapped = PerceptionWrapper(env, obs_model)
    obs, _ = wrapped.reset(seed=0)
    assert wrapped.observation_space.contains(obs)
    assert set(obs) == {"rgb", "depth", "depth_gt"}
    assert np.allclose(obs["depth"], obs_model.predict(torch.from_numpy(obs["rgb"])[None])[0].numpy())
    wrapped.close()


def test_latest_checkpoint_is_the_newest_finished_training_run(tmp_path, monkeypatch, geonet_ckpt):
    import shutil

    from uwrl.perception.checkpoint import CheckpointError, load_checkpoint

    monkeypatch.chdir(tmp_path)
    with pytest.raises(CheckpointError, match="make train EXP=geonet_depth"):
        load_checkpoint("latest", "geonet")
    for stamp, finished in (("2026-01-01_00-00-00", True), ("2026-01-02_00-00-00", True), ("2026-01-03_00-00-00", False)):
        d = tmp_path / "outputs" / "geonet_depth" / stamp
        d.mkdir(parents=True)
        shutil.copy(geonet_ckpt, d / "model.pt")
        if finished:
            (d / "metrics.json").write_text("{}")
    assert load_checkpoint("latest", "geonet")["path"].endswith("2026-01-02_00-00-00/model.pt")


# -- transmission escape ---------------------------------------------------------------------------
@pytest.fixture
def escape_env(tmp_path):
    from uwrl.build import make_env

    ck = tiny_perception_checkpoint("transmission_cnn", tmp_path)
    cfg = compose_cfg(["exp=transmission_escape", *TINY_OBSTACLE, f"perception.checkpoint={ck}"])
    return cfg, make_env(cfg, 1, seed=0)


def _policy(cfg, env, **kw):
    from omegaconf import OmegaConf

    from uwrl.algos.escape_policy import TransmissionEscape

    c = OmegaConf.merge(cfg.algo, kw)
    return TransmissionEscape(c, env)


def _hw(env):
    return tuple(env.observation_spec["transmission"].shape[-2:])


def _tmap(env, fill=0.9, clear=None, t_clear=0.05):
    """A map of near obstacles (t = ``fill``) with one clear region (y0, y1, x0, x1) far away."""
    h, w = _hw(env)
    t = torch.full((1, 1, h, w), fill)
    if clear is not None:
        y0, y1, x0, x1 = clear
        t[0, 0, y0:y1, x0:x1] = t_clear
    return t, h, w


def test_escape_turns_and_heaves_toward_the_clear_window_with_the_seed_signs(escape_env):
    cfg, env = escape_env
    p = _policy(cfg, env, kp_yaw=2.0, kp_heave=1.0, kp_surge=0.1, draw=False)
    h, w = _hw(env)
    t, h, w = _tmap(env, clear=(0, h // 2, w - w // 4, w))         # clear water up and to the right
    a, _, _ = p.act_greedy({"transmission": t})
    surge, yaw, heave = a[0].tolist()
    assert yaw > 0                                  # starboard: positive yaw rate (body FRD r)
    assert heave < 0                                # up: negative heave rate (NED)
    d_roi = -np.log(0.05) / p.beta                  # the window's mean relative depth
    assert surge == pytest.approx(min(1.0, 0.1 * d_roi), rel=1e-4)
    p.reset(1)
    t2, _, _ = _tmap(env, clear=(h // 4, h // 4 + h // 2, 0, w // 4))   # clear to the left, centred vertically
    yaw2 = p.act_greedy({"transmission": t2})[0][0, 1].item()
    assert yaw2 < 0


def test_escape_without_a_valid_direction_pitches_up_and_keeps_the_last_yaw(escape_env):
    cfg, env = escape_env
    p = _policy(cfg, env, invalid_surge=0.2, invalid_heave=0.5, draw=False)
    h, w = _hw(env)
    t, h, w = _tmap(env, clear=(0, h // 2, w - w // 4, w))
    yaw = p.act_greedy({"transmission": t})[0][0, 1].item()
    blocked, _, _ = _tmap(env, fill=0.9)            # everything near: no window below the threshold
    a = p.act_greedy({"transmission": blocked})[0][0].tolist()
    assert a == pytest.approx([0.2, yaw, -0.5])


def test_escape_policy_needs_the_continuous_mode(tmp_path):
    from uwrl.build import make_env

    ck = tiny_perception_checkpoint("transmission_cnn", tmp_path)
    cfg = compose_cfg(["exp=transmission_escape", *TINY_OBSTACLE, f"perception.checkpoint={ck}", "task.action_mode=discrete"])
    with pytest.raises(ValueError, match="action_mode=continuous"):
        _policy(cfg, make_env(cfg, 1, seed=0))


# -- the evaluation's metrics ------------------------------------------------------------------------
def test_obstacle_evaluation_reports_collisions_and_distance_made_good(train_tiny):
    final, run_dir = train_tiny("obstacle_straight", extra=["task.max_steps=60", "trainer.final_eval_episodes=3",
                                                            "sim.scene.density=0", "sim.scene.n_walls=0"])
    m = json.loads((run_dir / "metrics.json").read_text())
    # an empty field: straight ahead at 0.6 m/s for 6 s, no collision; the surge controller's rise costs a little
    assert m["eval/collision_rate"] == 0.0
    assert 2.8 < m["eval/distance_made_good"] < 3.6
    assert m["eval/control_hz"] > 0
    # the same field closed by walls along its edges: the north wall, 15 m ahead, stops every episode
    # with the hull's nose on it, the centre half a hull and half a wall short of 15 m
    final, run_dir = train_tiny("obstacle_straight", extra=["task.max_steps=300", "trainer.final_eval_episodes=2",
                                                            "sim.scene.density=0", "sim.scene.n_walls=0",
                                                            "sim.scene.enclose=true"])
    m = json.loads((run_dir / "metrics.json").read_text())
    assert m["eval/collision_rate"] == 1.0 and m["eval/success_rate"] == 0.0
    assert 14.0 < m["eval/distance_made_good"] < 15.0


def _fake_run(outputs, exp, stamp, made_good, task, sub=None, frames=0):
    d = outputs / exp / stamp
    (d / (sub or "")).mkdir(parents=True, exist_ok=True)
    m = {"eval/distance_made_good": made_good, "eval/distance_made_good_std": 0.5, "eval/collision_rate": 0.5,
         "eval/success_rate": 0.1, "eval/mean_return": 1.0, "eval/control_hz": 50.0, "task": task}
    (d / "metrics.json").write_text(json.dumps({**m, "frames": frames, "wall_s": 60.0}))
    if sub:
        (d / sub / "metrics.json").write_text(json.dumps({**m, "eval/distance_made_good": made_good / 2}))
    return d


def test_obstacle_table_takes_the_latest_runs_and_refuses_other_test_episodes(tmp_path):
    from uwrl.reports.obstacle_table import build_table, to_markdown

    task = {"control_hz": 10.0, "max_steps": 300, "scene": {"density": 10.0}, "camera": "416x128", "water": "coastal_1C",
            "physics_hz": 240.0, "success_distance_m": 15.0}
    _fake_run(tmp_path, "obstacle_straight", "2026-01-01_00-00-00", 9.0, task)
    _fake_run(tmp_path, "obstacle_straight", "2026-01-02_00-00-00", 5.0, task)
    _fake_run(tmp_path, "d3qn_simdepth", "2026-01-01_00-00-00", 10.0, task, sub="eval_geonet", frames=100)
    t = build_table(tmp_path)
    by = {r["label"]: r for r in t["rows"]}
    assert by["straight ahead"]["distance_made_good"] == 5.0                  # the newest run
    assert by["d3qn (a) simulator depth"]["vs_straight"] == pytest.approx(2.0)
    assert by["d3qn (a) evaluated on GeoNet depth"]["distance_made_good"] == 5.0
    assert "10.00 ± 0.50" in to_markdown(t)
    # the textured-scene evaluation is preferred and counts as the same episodes (same geometry)
    d = tmp_path / "d3qn_simdepth" / "2026-01-01_00-00-00" / "eval_geonet_sim.scene.texture-true"
    d.mkdir()
    d.joinpath("metrics.json").write_text(json.dumps({"eval/distance_made_good": 7.0, "eval/episodes": 50,
                                                      "task": {**task, "scene": {**task["scene"], "texture": True}}}))
    by = {r["label"]: r for r in build_table(tmp_path)["rows"]}
    row = by["d3qn (a) evaluated on GeoNet depth"]
    assert row["distance_made_good"] == 7.0 and row["textured"] and "textured scenes" in row["pipeline"]
    m = json.loads(d.joinpath("metrics.json").read_text())       # a geonet_odometry model: labelled as such
    d.joinpath("metrics.json").write_text(json.dumps({**m, "eval/perception": "geonet with navigation poses (x.pt)",
                                                      "eval/perception_pose_source": "odometry"}))
    labels = [r["label"] for r in build_table(tmp_path)["rows"]]
    assert "d3qn (a) evaluated on GeoNet-with-navigation-poses depth" in labels
    # a d3qn (b) training run: its config names the checkpoint, whose settings say where the poses came from
    from uwrl.perception.checkpoint import save_checkpoint
    from uwrl.perception.models.geonet import GeoNet
    from uwrl.perception.models.settings import GeoNetSettings

    b = _fake_run(tmp_path, "d3qn_monodepth", "2026-01-01_00-00-00", 4.0, task, frames=100)
    for poses in ("posenet", "odometry"):
        ck = save_checkpoint(tmp_path / f"{poses}.pt", GeoNet(GeoNetSettings(height=64, width=64, pose_source=poses)),
                             scale_factor=1.0)
        (b / "config.yaml").write_text(f"perception:\n  name: geonet\n  checkpoint: {ck}\n")
        labels = [r["label"] for r in build_table(tmp_path)["rows"]]
        assert ("d3qn (b) GeoNet-with-navigation-poses depth (beyond seed 000)" in labels) == (poses == "odometry")
        assert ("d3qn (b) GeoNet depth (seed 000)" in labels) == (poses == "posenet")
    # a newer (a) run without the GeoNet evaluation: the (a) row takes it, the evaluation row keeps the older run
    _fake_run(tmp_path, "d3qn_simdepth", "2026-01-03_00-00-00", 12.0, task, frames=100)
    by = {r["label"]: r for r in build_table(tmp_path)["rows"]}
    assert by["d3qn (a) simulator depth"]["distance_made_good"] == 12.0
    assert by["d3qn (a) evaluated on GeoNet-with-navigation-poses depth"]["distance_made_good"] == 7.0
    # a newer straight-ahead run on the first 10 test scenes does not displace the 50-scene one, and a
    # row scored on 10 scenes gets no ratio to a straight ahead scored on 50
    for name, made_good, n in (("2026-01-04_00-00-00", 6.0, 50), ("2026-01-05_00-00-00", 8.0, 10)):
        d = _fake_run(tmp_path, "obstacle_straight", name, made_good, task)
        m = json.loads(d.joinpath("metrics.json").read_text())
        d.joinpath("metrics.json").write_text(json.dumps({**m, "eval/episodes": n}))
    d = _fake_run(tmp_path, "obstacle_expert", "2026-01-01_00-00-00", 15.0, task)
    d.joinpath("metrics.json").write_text(json.dumps({**json.loads(d.joinpath("metrics.json").read_text()),
                                                      "eval/episodes": 10}))
    by = {r["label"]: r for r in build_table(tmp_path)["rows"]}
    assert by["straight ahead"]["distance_made_good"] == 6.0
    expert = next(r for r in by.values() if r["run"].startswith(str(d)))
    assert expert["vs_straight"] is None
    # a fine-tuned run names the run it started from and that run's frames beside its own
    ft = _fake_run(tmp_path, "obstacle_distill_depth_rl", "2026-01-01_00-00-00", 14.0, task, frames=100)
    (ft / "init_from.json").write_text(json.dumps({"run": str(tmp_path / "obstacle_distill_depth" / "x"), "frames": 7040}))
    md = to_markdown(build_table(tmp_path))
    row = next(ln for ln in md.splitlines() if ln.startswith("| DQN fine-tuned from the depth student"))
    assert "14.00" in row and "100 frames" in row and "from obstacle_distill_depth (7040 frames)" in row
    _fake_run(tmp_path, "obstacle_random", "2026-01-01_00-00-00", 3.0, {**task, "max_steps": 100})
    with pytest.raises(ValueError, match="max_steps"):
        build_table(tmp_path)


def test_policy_trained_on_sim_depth_evaluates_on_geonet_depth(train_tiny, tmp_path):
    from uwrl.train.evaluate_run import evaluate_run

    _, run_dir = train_tiny("d3qn_simdepth", extra=["trainer.total_frames=96", "algo.learning_starts=32"])
    ck = tiny_perception_checkpoint("geonet", tmp_path)
    m = evaluate_run(run_dir, episodes=2, perception="geonet", checkpoint=ck)
    saved = json.loads((run_dir / "eval_geonet" / "metrics.json").read_text())
    assert saved["eval/perception"].startswith("geonet") and ck in saved["eval/perception"]
    assert saved["eval/perception_pose_source"] == "posenet"
    assert "eval/distance_made_good" in m and (run_dir / "eval_geonet" / "run.mcap").is_file()
    from uwrl.recording import RunReader

    topics = RunReader(run_dir / "eval_geonet" / "run.mcap").topics()
    assert "/auv/depth" in topics and "/auv/depth_gt" in topics      # the prediction beside the ground truth
    # --set: the same evaluation in changed conditions, into its own folder, the change recorded
    m2 = evaluate_run(run_dir, episodes=2, perception="geonet", checkpoint=ck, changes=["sim.scene.texture=true"])
    saved2 = json.loads((run_dir / "eval_geonet_sim.scene.texture-true" / "metrics.json").read_text())
    assert saved2["eval/changes"] == "sim.scene.texture=true" and saved2["task"]["scene"]["texture"] is True
    assert {**saved2["task"]["scene"], "texture": False} == saved["task"]["scene"]
    assert m2["eval/distance_made_good"] == pytest.approx(m["eval/distance_made_good"], abs=3.0)
    with pytest.raises(ValueError, match="txture"):
        evaluate_run(run_dir, episodes=1, changes=["sim.scene.txture=true"])


def test_perception_swap_composes_in_a_fresh_interpreter():
    """``make eval --perception`` runs in a process that has imported nothing else: the schemas the
    composition needs must be registered by the CLI itself (this once failed outside pytest)."""
    import subprocess
    import sys

    code = ("from omegaconf import OmegaConf; from uwrl.train.evaluate_run import with_perception; "
            "print(with_perception(OmegaConf.create({'algo': {}}), 'geonet', '/tmp/x.pt', 'depth').perception.name)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip().splitlines()[-1] == "geonet", out.stderr[-400:]


def test_perceived_core_runs_the_model_on_active_rows_only():
    """A finished episode's row keeps its last map; the model sees only the rows still running."""
    from uwrl.envs.perceived import PerceivedCore

    class Core:                                   # 3 envs; the image of env i at step t is filled with 10*t + i
        n = 3
        observation_space = gym.spaces.Box(0, 255, (3, 2, 2), np.uint8)
        t = 0

        def reset(self, mask=None):
            self.t = 0
            return self.obs()

        def obs(self):
            return np.stack([np.full((3, 2, 2), 10 * self.t + i, np.uint8) for i in range(self.n)])

        def step(self, action, active=None):
            self.t += 1
            return self.obs(), np.zeros(3), np.zeros(3, bool), np.zeros(3, bool), {}

    class Observer:                               # "depth" = the image's mean; counts the images it saw
        in_key, out_key, high, seen = "rgb", "depth", 30.0, 0

        def out_shape(self, shape):
            return (1, shape[1], shape[2])

        def __call__(self, obs):
            self.seen += len(obs["rgb"])
            return {**obs, "depth": obs["rgb"][:, :1].astype(np.float32)}

    obs_model = Observer()
    core = PerceivedCore(Core(), obs_model)
    assert set(core.observation_space.spaces) == {"rgb", "depth"}
    first = core.reset()
    assert obs_model.seen == 3 and first["depth"][:, 0, 0, 0].tolist() == [0, 1, 2]
    out = core.step(np.zeros(3), active=np.array([True, False, True]))[0]
    assert obs_model.seen == 5                      # two more images, not three
    assert out["depth"][:, 0, 0, 0].tolist() == [10, 1, 12]   # env 1 kept its map of step 0
    assert out["rgb"][1, 0, 0, 0] == 11             # ... while its image is the core's
    assert core.t == 1 and core.n == 3              # everything else reads through to the core
