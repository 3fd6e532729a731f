"""Curriculum: frame- and performance-based stages, extension, resume, config schema."""
import pytest
from omegaconf import OmegaConf

from uwrl.train.curriculum import SEED_004_STAGES, Curriculum, CurriculumConfig


def test_seed_stages_are_the_papers():
    assert [(s["beta"], s["beta_max"]) for s in SEED_004_STAGES] == [
        (2.00, 4.35), (1.75, 4.10), (1.50, 3.85), (1.00, 3.35), (0.50, 2.85), (0.25, 2.50)]
    assert Curriculum().current == {"beta": 2.00, "beta_max": 4.35} and Curriculum().num_stages == 6


def test_frame_based_advance_at_the_right_frames():
    c = Curriculum(frames_per_stage=1000)
    assert not c.update(999) and c.index == 0
    assert c.update(1000) and c.index == 1 and c.stage_start == 1000
    assert not c.update(1999)
    assert c.update(3500) and c.index == 3 and c.stage_start == 3000   # a big batch crosses two boundaries
    assert c.update(10_000) and c.index == 5 and c.finished and c.current == {"beta": 0.25, "beta_max": 2.50}
    assert not c.update(20_000) and c.index == 5
    assert c.history == [(0, 0), (1000, 1), (3500, 3), (10_000, 5)]
    per = Curriculum(frames_per_stage=[10, 20, 30])   # stages past the list reuse its last entry
    assert [per.stage_end(k) for k in range(6)] == [10, 30, 60, 90, 120, 150]
    with pytest.raises(ValueError, match="backwards"):
        c.update(5)


def test_performance_based_advance_needs_threshold_and_min_frames():
    c = Curriculum(mode="performance", metric="eval/success_rate", threshold=0.8, min_frames=500)
    assert not c.update(100, {"eval/success_rate": 0.9})      # reached, but too early in the stage
    assert not c.update(600, {"eval/success_rate": 0.5})      # old enough, not reached
    assert not c.update(700, {"train/loss": 0.1})             # metric absent: nothing changes
    assert c.update(800, {"eval/success_rate": 0.8}) and c.index == 1 and c.stage_start == 800
    assert not c.update(1000, {"eval/success_rate": 1.0})     # the new stage's min_frames start again
    assert c.update(1300, {"eval/success_rate": 1.0}) and c.index == 2
    low = Curriculum(mode="performance", metric="eval/final_distance", threshold=0.3, higher_is_better=False,
                     max_frames=1000)
    assert not low.update(10, {"eval/final_distance": 0.5})
    assert low.update(20, {"eval/final_distance": 0.29})
    assert low.update(1020, {"eval/final_distance": 2.0}) and low.index == 2   # max_frames forces it
    with pytest.raises(ValueError, match="metric"):
        Curriculum(mode="performance", threshold=0.5)


def test_extension_past_the_seeds_last_stage():
    c = Curriculum(frames_per_stage=100, extra_stages=[{"beta": 0.10, "beta_max": 2.0}])
    assert c.num_stages == 7
    c.update(600)
    assert c.current == {"beta": 0.10, "beta_max": 2.0} and c.finished
    d = Curriculum(frames_per_stage=100)
    d.update(650)
    assert d.finished and d.index == 5
    d.extend([{"beta": 0.10, "beta_max": 2.0}, {"beta": 0.05, "beta_max": 1.5, "bound": 3.0}])
    assert d.update(650) and d.index == 6 and d.stage_start == 600   # the schedule holds: stage 6 began at 600
    assert d.update(700) and d.index == 7 and d.current["bound"] == 3.0


def test_state_round_trip_and_resume_with_more_stages():
    c = Curriculum(mode="performance", metric="m", threshold=1.0, min_frames=10)
    c.update(50, {"m": 2.0})
    c.update(70, {"m": 2.0})
    state = c.state_dict()
    r = Curriculum(mode="performance", metric="m", threshold=1.0, min_frames=10)
    r.load_state_dict(state)
    assert (r.index, r.stage_start, r.frames, r.history) == (c.index, c.stage_start, c.frames, c.history) == (2, 70, 70, [(0, 0), (50, 1), (70, 2)])
    assert not r.update(75, {"m": 2.0}) and r.update(80, {"m": 2.0}) and r.index == 3
    longer = Curriculum(mode="performance", metric="m", threshold=1.0, extra_stages=[{"beta": 0.1, "beta_max": 2.0}])
    longer.load_state_dict(state)   # an extension of the saved stages resumes
    other = Curriculum(stages=[{"beta": 1.0, "beta_max": 2.0}])
    with pytest.raises(ValueError, match="stages differ"):
        other.load_state_dict(state)


def test_apply_calls_set_stage_on_a_core():
    from uwrl.envs.underwater_waypoint import WaypointBatch

    core = WaypointBatch(2)
    c = Curriculum(frames_per_stage=10, extra_stages=[{"beta": 0.1, "beta_max": 2.0, "bound": 3.5}])
    c.update(65)
    c.apply(core)
    assert (core.s.beta, core.s.beta_max, core.s.bound) == (0.1, 2.0, 3.5)


def test_config_schema_with_omegaconf():
    base = OmegaConf.structured(CurriculumConfig)
    cfg = OmegaConf.merge(base, OmegaConf.create(
        "enabled: true\nmode: performance\nmetric: eval/success_rate\nthreshold: 0.9\nmin_frames_per_stage: 1000\n"
        "extra_stages:\n  - {beta: 0.1, beta_max: 2}\n"))
    obj = OmegaConf.to_object(cfg)
    c = Curriculum.from_config(obj)
    assert c.num_stages == 7 and c.stages[-1] == {"beta": 0.1, "beta_max": 2} and c.min_frames == 1000
    assert Curriculum.from_config(CurriculumConfig(stage_frames=[5, 5])).stage_end(2) == 15
    with pytest.raises(ValueError, match="mode"):
        OmegaConf.to_object(OmegaConf.merge(base, {"enabled": True, "mode": "sometimes"}))
    with pytest.raises(ValueError, match="not a finite number"):
        CurriculumConfig(enabled=True, stages=[{"beta": float("nan")}])
