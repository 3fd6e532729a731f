"""Domain randomisation (randomize=<preset>, uwrl/sim/randomize.py): seeded per-episode draws, each
part reaching the sim, none leaving everything as before, and bad ranges as one-line errors."""
import numpy as np
import pytest

from conftest import compose_cfg
from uwrl.build import make_core, make_task_core
from uwrl.config import validate
from uwrl.registry import TASKS
from uwrl.sim.hydrodynamics import FossenModel
from uwrl.sim.optics import load_water
from uwrl.sim.randomize import DomainRandomization, vary_params
from uwrl.sim.vehicles import load_vehicle

SMALL = ["sim.camera.width=64", "sim.camera.height=32", "task.max_steps=20"]
OBSTACLE = ["sim=underwater", "task=underwater_obstacle", "task.observation=both", *SMALL]
WAYPOINT = ["exp=auv_waypoint_ppo"]
NEUTRAL = ["randomize=underwater", "randomize.water.types=[]", "randomize.water.attenuation_scale=[1,1]",
           "randomize.water.backscatter_scale=[1,1]", "randomize.water.depth_offset=[0,0]",
           "randomize.light.probability=0", "randomize.camera.noise_std=[0,0]",
           "randomize.camera.forward_scatter=[0,0]", "randomize.camera.marine_snow=[0,0]",
           "randomize.vehicle.mass_scale=[1,1]", "randomize.vehicle.damping_sets=[]",
           "randomize.vehicle.thrust_scale=[1,1]", "randomize.current.speed=[0,0]"]


def rollout(core, actions):
    obs = [core.reset()]
    for a in actions:
        obs.append(core.step(a)[0])
    return obs


def same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    return np.array_equal(a, b)


def test_none_and_a_neutral_draw_leave_the_obstacle_task_bit_for_bit_as_built_without_randomisation():
    cfg = compose_cfg(OBSTACLE)
    bare = TASKS.get(cfg.task.name)   # the task's own builder, no randomisation hook
    from uwrl.build import make_sims, typed

    ref = bare(typed(cfg.task, "task"), make_sims(cfg, 2), 2, 0)
    actions = [np.array([3, 7]), np.array([2, 2]), np.array([9, 0])]
    want = rollout(ref, actions)
    none = make_task_core(compose_cfg([*OBSTACLE, "randomize=none"]), 2, 0)
    assert none.domain is None and all(same(a, b) for a, b in zip(rollout(none, actions), want))
    neutral = make_task_core(compose_cfg([*OBSTACLE, *NEUTRAL]), 2, 0)
    assert neutral.domain is not None and neutral.domain_draws[0] is None
    assert all(same(a, b) for a, b in zip(rollout(neutral, actions), want))   # drawn, applied, changes nothing
    assert neutral.domain_draws[1]["mass_kg"] == 13.5 and neutral.domain_draws[1]["light_intensity"] == 0.0


def test_same_seed_same_draws_other_seed_other_draws_and_each_part_reaches_the_sim():
    over = [*OBSTACLE, "randomize=underwater"]
    a, b, c = (make_task_core(compose_cfg(over), 2, s) for s in (0, 0, 1))
    for core in (a, b, c):
        core.reset()
    assert a.domain_draws == b.domain_draws and a.domain_draws != c.domain_draws
    assert a.domain_draws[0] != a.domain_draws[1]
    types = ["jerlov_IB", "jerlov_II", "jerlov_III", "coastal_1C", "coastal_3C"]
    import pybullet as p

    for core in (a, c):
        for sim, d in zip(core.sims, core.domain_draws):
            assert d["water"] in types and sim.water.name == d["water"]
            assert 0.95 * 13.5 <= d["mass_kg"] <= 1.15 * 13.5 and sim.params.mass == d["mass_kg"]
            assert p.getDynamicsInfo(sim.vehicle_id, -1, physicsClientId=sim.client)[0] == pytest.approx(d["mass_kg"])
            assert 0.71 <= d["thrust_scale"] <= 1.0
            assert sim.thrusters.forward_max[0] == pytest.approx(51.485 * d["thrust_scale"])   # T200 16 V maximum
            assert np.allclose(sim.current.mean[0], d["current_ned"]) and 0 <= d["current_speed"] <= 0.3
            assert sim.optics.depth_offset == d["depth_offset_m"] and sim.optics.noise_std == d["noise_std"]
            assert sim.optics.light_intensity == d["light_intensity"] and sim.optics.marine_snow == d["marine_snow"]
            preset = load_water(d["water"])
            np.testing.assert_allclose(sim.water.beta_B, preset.c * d["attenuation_scale"], rtol=1e-12)
            np.testing.assert_allclose(sim.water.backscatter_inf(3.0), preset.backscatter_inf(3.0) * d["backscatter_scale"],
                                       rtol=1e-12)
            vb, wu = (load_vehicle("bluerov2_heavy", {"parameter_set": s}) for s in ("vonbenzon2022", "wu2018"))
            w = d["damping_blend"]
            assert np.allclose(sim.params.damping_quadratic, (1 - w) * vb.damping_quadratic + w * wu.damping_quadratic)
            assert sim.params.added_mass.tolist() == vb.added_mass.tolist()
    # the next episode of an env draws anew; the controller keeps the nominal vehicle
    first = a.domain_draws[0]
    a.reset(np.array([True, False]))
    assert a.domain_draws[0] != first and a.controller.params.mass == 13.5
    assert "randomize" in a.describe() and a.describe()["randomize"]["applied"] == ["water", "light", "camera",
                                                                                     "vehicle", "current"]


def test_the_image_under_a_drawn_water_type_is_the_image_rendered_with_that_preset():
    drawn = make_task_core(compose_cfg([*OBSTACLE, *NEUTRAL, "randomize.water.types=[jerlov_III]"]), 1, 0)
    direct = make_task_core(compose_cfg([*OBSTACLE, "sim.water=jerlov_III"]), 1, 0)
    a, b = drawn.reset(), direct.reset()
    assert drawn.domain_draws[0]["water"] == "jerlov_III" and same(a, b)
    plain = make_task_core(compose_cfg(OBSTACLE), 1, 0).reset()      # coastal_1C: another image
    assert not np.array_equal(plain["rgb"], a["rgb"])


def test_a_drawn_current_carries_a_passive_vehicle_v_t_and_the_vehicle_draw_changes_its_rows():
    core = make_core(compose_cfg([*WAYPOINT, "randomize=dynamics"]), 4, 0)
    core.seed(3)
    core.reset()
    d = core.domain_draws
    v = np.array([x["current_ned"] for x in d])
    assert all(0 <= x["current_speed"] <= 0.3 for x in d) and np.abs(v).max() > 0
    # drifting with the water from the start: no relative velocity, so no drag; after t the displacement is v t
    core.model.reset(np.zeros(6), np.concatenate([v, np.zeros((4, 3))], 1))
    for _ in range(50):
        core.step(np.zeros((4, 5)))
    np.testing.assert_allclose(core.model.position[:, :2], v[:, :2] * 5.0, atol=1e-9)
    # thrust, mass and damping per row: a row is the model of vary_params' vehicle
    p0 = core.params
    assert core.model._dl.shape == (4, 6) and not np.allclose(core.model._dl[0], core.model._dl[1])
    assert all(0.7 <= x["damping_scale"] <= 1.3 and 0.8 <= x["thrust_scale"] <= 1.0 for x in d)
    assert d[2]["mass_kg"] == pytest.approx(p0.mass * d[2]["mass_scale"])


def test_a_varied_row_follows_the_vehicle_built_with_those_parameters():
    p = load_vehicle("bluerov2_heavy")
    wu = load_vehicle("bluerov2_heavy", {"parameter_set": "wu2018"})
    batch = FossenModel(p, n=3, physics_hz=240.0, control_hz=20.0)
    batch.vary([1], mass_scale=[1.12], damping_linear=wu.damping_linear[None], damping_quadratic=wu.damping_quadratic[None],
               thrust_scale=[0.8])
    one = FossenModel(vary_params(p, 1.12, wu.damping_linear, wu.damping_quadratic, 0.8), n=1, physics_hz=240.0,
                      control_hz=20.0)
    nominal = FossenModel(p, n=1, physics_hz=240.0, control_hz=20.0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        cmd = rng.uniform(-1, 1, 8)
        batch.step(np.stack([cmd] * 3))
        one.step(cmd[None])
        nominal.step(cmd[None])
    np.testing.assert_allclose(batch.nu[1], one.nu[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(batch.eta[1], one.eta[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(batch.nu[[0, 2]], np.stack([nominal.nu[0]] * 2), rtol=0, atol=1e-12)
    assert np.abs(batch.nu[1] - batch.nu[0]).max() > 1e-2


def test_waypoint_draws_are_seeded_and_move_no_waypoint():
    cores = [make_core(compose_cfg([*WAYPOINT, f"randomize={r}"]), 8, 0) for r in ("dynamics", "dynamics", "none")]
    for core, seed in zip(cores, (5, 5, 5)):
        core.seed(seed)
        core.reset()
    assert cores[0].domain_draws == cores[1].domain_draws
    for _ in range(3):     # later episodes too: the draws and their current take nothing from the waypoints' stream
        np.testing.assert_array_equal(cores[0].waypoint, cores[2].waypoint)
        for core in (cores[0], cores[2]):
            core.step(np.zeros((8, 5)))
            core.reset(np.arange(8) % 2 == 0)
    cores[1].seed(6)
    cores[1].reset()
    assert cores[0].domain_draws != cores[1].domain_draws
    assert cores[0].describe()["randomize"]["applied"] == ["vehicle", "current"]


def test_a_state_only_task_records_the_optics_as_not_applied():
    core = make_core(compose_cfg([*WAYPOINT, "randomize=underwater", "randomize.vehicle.damping_sets=[]"]), 2, 0)
    core.reset()
    assert set(core.domain_draws[0]) >= {"mass_kg", "current_ned"} and "water" not in core.domain_draws[0]
    assert "renders no camera" in core.describe()["randomize"]["not_applied"]


@pytest.mark.parametrize("over, expect", [
    (["randomize.vehicle.mass_scale=[1.2,1.0]"], "randomize.vehicle.mass_scale: low 1.2 > high 1"),
    (["randomize.water.types=[jerlov_X]"], "unknown water jerlov_X; known: coastal_1C"),
    (["randomize.light.probability=1.5"], "randomize.light.probability must be in [0, 1]"),
    (["randomize.current.speed=[0.3]"], "randomize.current.speed must be [low, high]"),
])
def test_a_bad_range_is_one_line_with_the_fix(over, expect):
    with pytest.raises(ValueError) as e:
        validate(compose_cfg([*OBSTACLE, "randomize=underwater", *over]))
    msg = str(e.value)
    assert expect in msg and "fix:" in msg and "\n" not in msg


def test_a_vehicle_without_the_named_parameter_sets_and_a_task_without_randomisation_are_one_line():
    with pytest.raises(ValueError, match=r"vehicle 'girona500' has no parameter set 'vonbenzon2022' .*randomize=dynamics"):
        make_core(compose_cfg([*WAYPOINT, "randomize=underwater"]), 2, 0)
    with pytest.raises(ValueError, match=r"task=arm_reach has no domain randomisation \(fix: randomize=none"):
        make_core(compose_cfg(["exp=arm_dqn_a_state", "randomize=dynamics"]), 1, 0)
    assert not DomainRandomization.from_mapping(None).active      # a run's config.yaml from before: off


def test_episode_records_carry_their_draw():
    import torch

    from uwrl.train.evaluate import run_episodes

    cfg = compose_cfg([*OBSTACLE, "randomize=water_only", "task.max_steps=3"])
    out = run_episodes(cfg, lambda obs: (torch.zeros(2, dtype=torch.int64), None), 2, "test", keep=2)
    waters = [ep["domain"]["water"] for ep in out["episodes"]]
    assert all(w in ("jerlov_IB", "jerlov_II", "jerlov_III", "coastal_1C", "coastal_3C") for w in waters)


def test_a_draw_travels_as_one_row_beside_the_observations_and_decodes_to_itself():
    import torch

    from uwrl.build import make_env

    env = make_env(compose_cfg([*OBSTACLE, "randomize=underwater", "task.max_steps=2"]), 2, 0)
    core, sampler = env.core, env.core.domain
    td = env.reset()
    assert td["domain"].dtype == torch.float64 and td["domain"].shape == (2, sampler.width)
    assert [sampler.decode(r) for r in td["domain"].numpy()] == core.domain_draws      # every key, exact
    assert {k: type(v) for k, v in core.domain_draws[0].items()}["marine_snow"] is int
    first = list(core.domain_draws)
    for _ in range(2):                       # the episode's last step still carries its own draw
        td = env.rand_step(td)
        assert [sampler.decode(r) for r in td["next", "domain"].numpy()] == first
        td = env.step_mdp(td)
    td = env.reset(td.set("_reset", torch.ones(2, 1, dtype=torch.bool)))
    assert [sampler.decode(r) for r in td["domain"].numpy()] == core.domain_draws != first
    assert sampler.decode(sampler.encode([None])[0]) is None
    with pytest.raises(ValueError, match="domain row has 3 values.*fix: decode with the sampler"):
        sampler.decode(np.zeros(3))


def _draws_after_each_reset(core, episodes: int, draws: list) -> None:
    """Step ``core`` (zero actions) through ``episodes`` episode ends, resetting the envs that end;
    append each reset env's draw, env by env, to ``draws``."""
    zero = np.zeros(core.action_space.shape, core.action_space.dtype) if core.action_space.shape else 0
    for _ in range(episodes):
        done = np.zeros(core.n, bool)
        while not done.any():
            _, _, term, trunc, _ = core.step(np.stack([zero] * core.n))
            done = term | trunc
        core.reset(done)
        draws += [(int(i), core.domain_draws[i]) for i in np.flatnonzero(done)]


@pytest.mark.parametrize("over", [[*OBSTACLE, "randomize=underwater", "task.max_steps=2"],
                                  [*WAYPOINT, "randomize=dynamics", "task.max_steps=2"]], ids=["obstacle", "waypoint"])
def test_a_resumed_core_goes_on_with_the_draws_an_uninterrupted_one_makes_next(over):
    cfg = compose_cfg(over)
    a = make_task_core(cfg, 2, 0)
    a.reset()
    _draws_after_each_reset(a, 2, [])
    saved = (a.rng.bit_generator.state, a.stream_state())          # what a checkpoint keeps (env_rng, env_stream)
    after = []
    _draws_after_each_reset(a, 2, after)                           # the uninterrupted run goes on
    b, fresh = make_task_core(cfg, 2, 0), make_task_core(cfg, 2, 0)
    b.rng.bit_generator.state = saved[0]
    b.load_stream_state(saved[1])
    b.reset()                                                      # a resumed collector resets every env
    resumed = [(i, d) for i, d in enumerate(b.domain_draws)]
    _draws_after_each_reset(b, 1, resumed)
    assert resumed == after                                        # env by env, the same draws in order
    fresh.reset()
    assert fresh.domain_draws != b.domain_draws                    # without the saved state: the first draws again


@pytest.mark.slow
def test_a_training_run_records_every_episode_with_its_draw_and_the_ranges(train_tiny):
    from uwrl.recording.reader import RunReader

    final, run_dir = train_tiny("auv_waypoint_ppo", extra=["randomize=dynamics", "logger.train_episode_fraction=1",
                                                             "task.max_steps=10"])
    assert "randomize:" in (run_dir / "config.yaml").read_text()          # the ranges
    import json

    assert json.loads((run_dir / "metrics.json").read_text())["task"]["randomize"]["applied"] == ["vehicle", "current"]
    eps = RunReader(run_dir / "run.mcap").episodes()
    for kind in ("train", "eval"):
        got = [e for e in eps if e["kind"] == kind]
        assert got and all(0.8 <= e["info"]["domain"]["thrust_scale"] <= 1.0 for e in got), kind
    train = [e["info"]["domain"] for e in eps if e["kind"] == "train"]
    assert len({d["mass_kg"] for d in train}) == len(train)               # a new draw each episode


# lockstep episodes: 8 steps (one collector batch of 32 frames over 4 envs), no bound exit
LOCKSTEP = ["randomize=dynamics", "logger.train_episode_fraction=1", "task.max_steps=8", "task.bound=50"]


def train_draws(run_dir) -> list[dict]:
    from uwrl.recording.reader import RunReader

    return [e["info"]["domain"] for e in RunReader(run_dir / "run.mcap").episodes() if e["kind"] == "train"]


@pytest.mark.slow
def test_a_resumed_training_run_goes_on_with_the_draws_of_an_uninterrupted_one(train_tiny, tmp_path):
    _, whole = train_tiny("auv_waypoint_ppo", [*LOCKSTEP, "trainer.total_frames=256"])
    _, part = train_tiny("auv_waypoint_ppo", [*LOCKSTEP, "trainer.total_frames=128"])
    k = len(train_draws(part))
    train_tiny("auv_waypoint_ppo", [*LOCKSTEP, "trainer.total_frames=256", f"resume={part}"], run_dir=tmp_path / "hydra-new")
    got, want = train_draws(part), train_draws(whole)
    assert k >= 2 and len(want) >= k + 3 and got[:k] == want[:k]
    # env 0's episode drawn at the checkpoint is not played; the resumed run takes the next draws
    assert got[k:len(want) - 1] == want[k + 1:]


@pytest.mark.slow
def test_a_multiprocess_run_records_its_training_episodes_with_the_workers_draws(train_tiny):
    from uwrl.sim.randomize import DOMAIN_STREAM

    _, run_dir = train_tiny("auv_waypoint_ppo", [*LOCKSTEP, "trainer.curriculum.enabled=false",
                                                  "trainer.collector=multiprocess", "trainer.collector_workers=2"])
    got = train_draws(run_dir)
    # env 0 is worker 0's first env; worker 0 steps 2 envs on the run's seed (0), so in lockstep its
    # episodes take every second draw of that seed's stream
    sampler = make_task_core(compose_cfg(["exp=auv_waypoint_ppo", *LOCKSTEP]), 2, 0).domain
    rng = np.random.default_rng([0, DOMAIN_STREAM])
    stream = [sampler.draw(rng) for _ in range(2 * (len(got) + 8))][0::2]
    assert len(got) >= 3 and got[0] in stream[:4]
    j = stream.index(got[0])            # after the collector's own resets at start-up
    assert got == stream[j:j + len(got)]
