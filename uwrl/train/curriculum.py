"""Curriculum: a list of task-parameter stages, advanced by frames or by reached performance.

A stage is a plain dict of task parameters (e.g. ``{"beta": 0.5, "beta_max": 2.85}``); the
trainer calls :meth:`Curriculum.update` after each collection batch and, when it returns True,
:meth:`Curriculum.apply` on the task core (``core.set_stage(**stage)``). Stages are data, so
the seed's six stages can be extended past the last one (``extra_stages``).

Modes
    ``frames``       stage k runs for ``frames_per_stage`` frames (or ``stage_frames[k]``):
                     the schedule is fixed in advance and does not depend on the batch size
                     (a batch that crosses several boundaries lands in the right stage).
    ``performance``  advance one stage when ``metrics[metric]`` reaches ``threshold`` (>= when
                     ``higher_is_better``, else <=) *and* the stage has run ``min_frames``
                     frames; ``max_frames`` > 0 advances anyway after that many frames.
                     An update whose metrics lack ``metric`` changes nothing (evaluations are
                     periodic; pass their metrics when they arrive).

After the last stage the curriculum stays there (``finished``). ``state_dict`` /
``load_state_dict`` carry everything for resume; a resumed run may have *more* stages than the
saved one (an extension), but the saved stages must be a prefix of the new list.

Config schema (:class:`CurriculumConfig`): OmegaConf cannot validate ``list[dict[str, float]]``
robustly (an integer like ``2`` in a YAML stage fails its float check, and nested typed lists
break on merge), so ``stages`` is ``list[dict[str, Any]]``: readable YAML
(``- {beta: 2.0, beta_max: 4.35}``) and Hydra overrides
(``trainer.curriculum.extra_stages=[{beta:0.1,beta_max:2.0}]``), with the values checked here
(finite numbers, or strings/bools for non-numeric task settings) and by the core's
``set_stage``.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

__all__ = ["Curriculum", "CurriculumConfig", "SEED_004_STAGES"]

#: seed 004, section 3.2: (beta, beta_max) in metres, 1 000 000 time steps each, bound 4.35 m throughout
SEED_004_STAGES: tuple[dict[str, float], ...] = tuple(
    {"beta": b, "beta_max": bm}
    for b, bm in ((2.00, 4.35), (1.75, 4.10), (1.50, 3.85), (1.00, 3.35), (0.50, 2.85), (0.25, 2.50))
)
MODES = ("frames", "performance")


def _err(msg: str) -> ValueError:
    return ValueError(f"curriculum: {msg}")


def _check_stages(stages) -> list[dict[str, Any]]:
    out = []
    if isinstance(stages, (str, bytes)) or not isinstance(stages, Sequence) and not hasattr(stages, "__iter__"):
        raise _err(f"stages must be a list of dicts of task parameters (got {stages!r}) (fix: e.g. [{{beta: 2.0, beta_max: 4.35}}])")
    for i, st in enumerate(stages):
        if not isinstance(st, Mapping) and not hasattr(st, "items"):
            raise _err(f"stage {i} is {st!r}, not a dict of task parameters (fix: e.g. {{beta: 2.0, beta_max: 4.35}})")
        st = {str(k): v for k, v in st.items()}
        if not st:
            raise _err(f"stage {i} is empty (fix: give at least one task parameter)")
        for k, v in st.items():
            if isinstance(v, bool) or isinstance(v, str):
                continue
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise _err(f"stage {i}: {k}={v!r} is not a finite number, string or bool (fix: give a scalar)")
        out.append(st)
    if not out:
        raise _err("no stages (fix: give at least one stage, or leave stages unset for the seed's six)")
    return out


class Curriculum:
    """``Curriculum(stages=None, mode="frames", frames_per_stage=1_000_000, ...)``; ``stages=None``
    means the seed's six (beta, beta_max) stages; ``extra_stages`` are appended."""

    def __init__(
        self,
        stages: Sequence[Mapping[str, Any]] | None = None,
        mode: str = "frames",
        frames_per_stage: int | Sequence[int] = 1_000_000,
        metric: str | None = None,
        threshold: float | None = None,
        min_frames: int = 0,
        higher_is_better: bool = True,
        max_frames: int = 0,
        extra_stages: Sequence[Mapping[str, Any]] = (),
    ):
        base = [dict(s) for s in SEED_004_STAGES] if stages is None else list(stages)
        self.stages = _check_stages([*base, *extra_stages])
        if mode not in MODES:
            raise _err(f"mode must be one of {', '.join(MODES)} (got {mode!r})")
        self.mode = mode
        if isinstance(frames_per_stage, (int, float)) and not isinstance(frames_per_stage, bool):
            self._frames_each, self._frames_list = int(frames_per_stage), None
            if frames_per_stage <= 0 or int(frames_per_stage) != frames_per_stage:
                raise _err(f"frames_per_stage must be an integer > 0 (got {frames_per_stage!r})")
        else:
            lst = [int(f) for f in frames_per_stage]
            if not lst or any(f <= 0 for f in lst):
                raise _err(f"frames_per_stage must be integers > 0 (got {list(frames_per_stage)!r})")
            self._frames_each, self._frames_list = lst[-1], lst   # stages past the list reuse its last entry
        if mode == "performance":
            if not metric:
                raise _err("performance mode needs a metric name (fix: e.g. metric='eval/success_rate')")
            if threshold is None or not math.isfinite(float(threshold)):
                raise _err(f"performance mode needs a finite threshold (got {threshold!r})")
        if int(min_frames) < 0 or int(max_frames) < 0:
            raise _err(f"min_frames and max_frames must be >= 0 (got {min_frames}, {max_frames})")
        if max_frames and max_frames < min_frames:
            raise _err(f"max_frames ({max_frames}) must be 0 (off) or >= min_frames ({min_frames})")
        self.metric = metric
        self.threshold = None if threshold is None else float(threshold)
        self.min_frames = int(min_frames)
        self.max_frames = int(max_frames)
        self.higher_is_better = bool(higher_is_better)
        self.index = 0
        self.stage_start = 0          # frame at which the present stage began
        self.frames = 0               # last frame count seen
        self.history: list[tuple[int, int]] = [(0, 0)]   # (frame, stage) at each change

    # -- construction ---------------------------------------------------------------------------
    @classmethod
    def from_config(cls, cfg: "CurriculumConfig | Any") -> "Curriculum":
        stages = getattr(cfg, "stages", None)
        stage_frames = list(getattr(cfg, "stage_frames", None) or [])
        return cls(
            stages=None if stages is None else [dict(s) for s in stages],
            mode=cfg.mode,
            frames_per_stage=stage_frames or cfg.frames_per_stage,
            metric=cfg.metric if cfg.mode == "performance" else None,
            threshold=cfg.threshold if cfg.mode == "performance" else None,
            min_frames=cfg.min_frames_per_stage,
            higher_is_better=cfg.higher_is_better,
            max_frames=cfg.max_frames_per_stage,
            extra_stages=[dict(s) for s in (getattr(cfg, "extra_stages", None) or [])],
        )

    def extend(self, stages: Sequence[Mapping[str, Any]]) -> None:
        """Append stages (e.g. ``[{"beta": 0.10, "beta_max": 2.0}]``) past the last one."""
        self.stages = self.stages + _check_stages(stages)

    # -- queries ----------------------------------------------------------------------------------
    @property
    def current(self) -> dict[str, Any]:
        return dict(self.stages[self.index])

    @property
    def num_stages(self) -> int:
        return len(self.stages)

    @property
    def finished(self) -> bool:
        """On the last stage (nothing left to advance to)."""
        return self.index == len(self.stages) - 1

    def stage_length(self, k: int) -> int:
        """Frames of stage k in frames mode."""
        if self._frames_list is None:
            return self._frames_each
        return self._frames_list[k] if k < len(self._frames_list) else self._frames_each

    def stage_end(self, k: int) -> int:
        """Frame at which stage k ends in frames mode (the fixed schedule)."""
        return sum(self.stage_length(j) for j in range(k + 1))

    # -- stepping -----------------------------------------------------------------------------------
    def update(self, frames: int, metrics: Mapping[str, float] | None = None) -> bool:
        """Feed the total frame count (and any fresh metrics); True when the stage changed."""
        frames = int(frames)
        if frames < self.frames:
            raise _err(f"frames went backwards ({self.frames} -> {frames}) (fix: pass the run's total frame count)")
        self.frames = frames
        start = self.index
        if self.mode == "frames":
            while not self.finished and frames >= self.stage_end(self.index):
                self.stage_start = self.stage_end(self.index)
                self.index += 1
        elif not self.finished:
            ran = frames - self.stage_start
            value = None if metrics is None else metrics.get(self.metric)
            reached = False
            if value is not None and math.isfinite(float(value)):
                v = float(value)
                reached = v >= self.threshold if self.higher_is_better else v <= self.threshold
            if (reached and ran >= self.min_frames) or (self.max_frames and ran >= self.max_frames):
                self.index += 1
                self.stage_start = frames
        if self.index != start:
            self.history.append((frames, self.index))
            return True
        return False

    def apply(self, core) -> None:
        """Set the present stage on a task core (anything with ``set_stage(**params)``)."""
        core.set_stage(**self.current)

    def describe(self) -> dict[str, Any]:
        return {"stage": self.index, "of": len(self.stages), **self.current, "stage_start_frame": self.stage_start}

    # -- resume ---------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {"index": self.index, "stage_start": self.stage_start, "frames": self.frames,
                "history": [list(h) for h in self.history], "stages": copy.deepcopy(self.stages)}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        saved = [dict(s) for s in state["stages"]]
        if saved != self.stages[:len(saved)]:
            raise _err("the checkpoint's stages differ from the configured ones (fix: resume with the same stages; "
                       "appending stages after the saved ones is allowed)")
        self.index = int(state["index"])
        self.stage_start = int(state["stage_start"])
        self.frames = int(state["frames"])
        self.history = [tuple(int(x) for x in h) for h in state["history"]]


@dataclass
class CurriculumConfig:
    """Trainer-level schema (e.g. ``TrainerConfig.curriculum``); ``enabled=False`` = no curriculum.

    ``stages`` default to the seed's six; ``extra_stages`` are appended (extensions past the
    seed's last stage). See the module docstring for why stages are ``list[dict[str, Any]]``.
    """

    enabled: bool = False
    stages: list[dict[str, Any]] = field(default_factory=lambda: [dict(s) for s in SEED_004_STAGES])
    extra_stages: list[dict[str, Any]] = field(default_factory=list)
    mode: str = "frames"                  # frames | performance
    frames_per_stage: int = 1_000_000     # frames mode (the seed: 1 000 000 time steps per stage)
    stage_frames: list[int] = field(default_factory=list)  # frames mode, per stage (empty = frames_per_stage)
    metric: str = "eval/success_rate"     # performance mode: a metric the trainer logs
    threshold: float = 0.8
    higher_is_better: bool = True         # False for distances (e.g. eval/final_distance <= 0.3)
    min_frames_per_stage: int = 0
    max_frames_per_stage: int = 0         # performance mode: advance anyway after this many (0 = never)

    def __post_init__(self) -> None:
        if self.enabled:
            Curriculum.from_config(self)   # runs every check with one-line errors
        elif self.mode not in MODES:
            raise _err(f"mode must be one of {', '.join(MODES)} (got {self.mode!r})")
