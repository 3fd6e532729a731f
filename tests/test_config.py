"""Every config composes and validates; registries and config files agree (bad CLI input: test_bad_inputs.py)."""

import pytest

from conftest import compose_cfg, repository_experiments
from uwrl.cli.common import known_options
from uwrl.config import validate
from uwrl.registry import ALGOS, GROUP_REGISTRIES

EXPERIMENTS = repository_experiments()


def components(group: str) -> list[str]:
    """The group's files that declare a component (extend its schema); the others patch one, e.g.
    conf/logger/tensorboard.yaml adds a tracker to the MCAP record (logger=[mcap,tensorboard])."""
    from uwrl.paths import CONF_DIR

    return [n for n in known_options(group) if f"/schema/{group}/" in (CONF_DIR / group / f"{n}.yaml").read_text()]


def test_every_registry_key_has_a_config_file_and_back():
    for group, reg in GROUP_REGISTRIES.items():
        assert set(reg.names()) == set(components(group)), group


@pytest.mark.parametrize("exp", EXPERIMENTS)
def test_every_experiment_composes_validates_and_names_itself(exp):
    cfg = compose_cfg([f"exp={exp}"])
    typed = validate(cfg)
    assert cfg.exp_name == exp
    for group in GROUP_REGISTRIES:
        assert typed.__dict__[group].name in known_options(group)


def _select(group: str, name: str) -> list[str]:
    """A trainer is chosen through an algorithm that it runs."""
    if group != "trainer":
        return [f"{group}={name}"]
    return [f"algo={next(e.name for e in ALGOS.entries() if e.info.get('trainer') == name)}"]


@pytest.mark.parametrize("group", ["sim", "task", "perception", "algo", "trainer", "logger"])
def test_every_group_option_composes(group):
    for name in known_options(group):
        validate(compose_cfg(_select(group, name)))


def test_group_files_name_their_registry_key():
    for group in GROUP_REGISTRIES:
        for name in components(group):
            assert compose_cfg(_select(group, name))[group].name == name


def test_the_algorithm_chooses_its_trainer_and_a_contrary_override_is_one_line():
    for e in ALGOS.entries():
        assert compose_cfg([f"algo={e.name}"]).trainer.name == e.info["trainer"], e.name
    with pytest.raises(ValueError, match="trainer=offpolicy, not trainer=onpolicy"):
        validate(compose_cfg(["algo=dqn", "trainer=onpolicy"]))


def test_experiments_name_neither_their_trainer_nor_themselves():
    from uwrl.cli.common import CONF_DIR

    for exp in EXPERIMENTS:
        text = (CONF_DIR / "exp" / f"{exp}.yaml").read_text()
        assert "/trainer:" not in text and "exp_name:" not in text, exp


def test_arm_experiments_carry_the_gymnasium_variants():
    from uwrl.envs.arm_reach import ARM_REACH_VARIANTS

    for v, settings in ARM_REACH_VARIANTS.items():
        task = compose_cfg([f"exp=arm_dqn_{v.lower()}"]).task
        for k, value in settings.items():
            assert task[k] == value, (v, k)


def test_appended_unknown_key_is_rejected():
    with pytest.raises(ValueError, match="algo.lrr"):
        validate(compose_cfg(["+algo.lrr=1"]))


@pytest.mark.parametrize("overrides, key", [
    (["exp=arm_dqn_a", "task.dtheta=nan"], "dtheta"), (["exp=arm_dqn_a", "task.success_radius=nan"], "success_radius"),
    (["exp=arm_dqn_b", "task.noise_std=nan"], "noise_std"), (["exp=arm_dqn_c", "task.target_speed=inf"], "target_speed"),
    (["exp=arm_dqn_a_potential", "task.reward_scale=0"], "reward_scale"),
    (["exp=auv_waypoint_ppo", "task.bound=inf"], "bound"), (["exp=obstacle_straight", "task.band_tolerance=nan"], "band_tolerance"),
    (["exp=quickstart", "sim.base_x=nan"], "base_x"), (["exp=quickstart", "device=gpu"], "device"),
])
def test_validate_rejects_non_finite_task_and_sim_numbers(overrides, key):
    """What preflight runs: the task's own checks, through the schema (not a late training failure)."""
    with pytest.raises(ValueError, match=key) as e:
        validate(compose_cfg(overrides))
    assert "fix" in str(e.value)
