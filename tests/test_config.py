"""Every config composes and validates; registries and config files agree; bad input is one line."""
import subprocess
import sys

import pytest

from conftest import compose_cfg
from uwrl.cli.common import CONF_DIR, known_options
from uwrl.config import validate
from uwrl.registry import GROUP_REGISTRIES, load_all

EXPERIMENTS = known_options("exp")


def test_every_registry_key_has_a_config_file_and_back():
    load_all()
    for group, reg in GROUP_REGISTRIES.items():
        assert set(reg.names()) == set(known_options(group)), group


@pytest.mark.parametrize("exp", EXPERIMENTS)
def test_every_experiment_composes_validates_and_names_itself(exp):
    cfg = compose_cfg([f"exp={exp}"])
    typed = validate(cfg)
    assert cfg.exp_name == exp
    for group in GROUP_REGISTRIES:
        assert typed.__dict__[group].name in known_options(group)


@pytest.mark.parametrize("group", ["sim", "task", "perception", "algo", "trainer", "logger"])
def test_every_group_option_composes(group):
    for name in known_options(group):
        validate(compose_cfg([f"{group}={name}"]))


def test_group_files_name_their_registry_key():
    for group in GROUP_REGISTRIES:
        for name in known_options(group):
            assert compose_cfg([f"{group}={name}"])[group].name == name


def test_arm_experiments_carry_the_gymnasium_variants():
    from uwrl.envs.arm_reach import ARM_REACH_VARIANTS

    for v, settings in ARM_REACH_VARIANTS.items():
        task = compose_cfg([f"exp=arm_dqn_{v.lower()}"]).task
        for k, value in settings.items():
            assert task[k] == value, (v, k)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "uwrl.cli.train", *args], capture_output=True, text=True,
                          timeout=120, cwd=CONF_DIR.parent)


@pytest.mark.parametrize("args, expect", [
    (["sim=nosuch"], "unknown sim 'nosuch'; known: arm2d"),
    (["exp=nosuch"], "unknown exp 'nosuch'; known:"),
    (["trainer.total_frames=abc"], "trainer.total_frames"),
    (["trainer.total_frames=-5"], "trainer.total_frames must be > 0"),
    (["algo.lrr=1"], "algo.lrr"),
    (["algo.target_update=sometimes"], "algo.target_update must be hard or soft"),
])
def test_bad_config_fails_in_one_line(args, expect):
    r = _cli(*args)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert expect in lines[0]
    assert "fix" in lines[0] or "known" in lines[0] or "must" in lines[0]


def test_appended_unknown_key_is_rejected():
    with pytest.raises(ValueError, match="algo.lrr"):
        validate(compose_cfg(["+algo.lrr=1"]))
