"""A search's settings (conf/search/<name>.yaml) and its space: each parameter in Hydra's sweep
syntax (``interval(1e-4, 3e-3)``, ``tag(log, interval(...))``, ``tag(int, interval(2, 10))``,
``choice(a, b)``, ``range(a, b, s)``,
as hydra-optuna-sweeper reads it), turned into Optuna distributions."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

from omegaconf import MISSING, DictConfig, OmegaConf

from uwrl.paths import CONF_DIR


@dataclass
class PrunerSpec:
    """Early stopping on the periodic validation metric (Optuna's pruners)."""
    name: str = "median"                  # median | successive_halving (ASHA) | threshold | none
    n_startup_trials: int = 3             # median: trials that run to the end before any is pruned
    warmup_frames: int = 0                # median, threshold: no pruning before this many frames
    min_frames: int = 0                   # successive_halving: the first rung (frames); 0 = Optuna's auto
    reduction_factor: int = 3             # successive_halving: 1 in reduction_factor trials goes on at each rung
    lower: Optional[float] = None         # threshold: prune below (a maximised metric) ...
    upper: Optional[float] = None         # ... or above (a minimised one)


@dataclass
class TrialSpec:
    num_cpus: float = 1.0                 # Ray resources a trial holds
    num_gpus: float = 0.0
    threads: int = 1                      # the trial's torch threads (threads=)
    retries: int = 1                      # reruns of a trial that crashed or was killed; it resumes from its checkpoint
    poll_s: float = 2.0                   # how often its validation curve is read for the pruner


@dataclass
class RaySpec:
    address: Optional[str] = None         # an existing cluster (auto | host:port); null = a local head
    num_cpus: Optional[int] = None        # the local head's CPUs; null = the machine's cores
    num_gpus: Optional[int] = None


@dataclass
class SearchSpec:
    exp: str = MISSING                    # the experiment every trial starts from (conf/exp/)
    metric: str = MISSING                 # a validation metric of history.json (eval/...), the objective
    direction: str = "minimize"           # minimize | maximize
    params: dict = field(default_factory=dict)      # key: Hydra sweep expression
    overrides: list = field(default_factory=list)   # fixed for every trial (the budget, the cadence of validation)
    n_trials: int = 16
    max_concurrent: int = 1               # trials running at once
    time_budget_min: Optional[float] = None   # no new trial starts after this many minutes (running ones finish)
    sampler_seed: int = 0                 # TPE's seed
    n_startup_trials: int = 5             # TPE: random trials before the model takes over
    train_seed: int = 0                   # the trials' training seed (seed=)
    rerun_seeds: list = field(default_factory=lambda: [1])   # the best configuration, retrained on these seeds, evaluated on the test seeds
    storage: Optional[str] = None         # an Optuna storage URL every trial reaches; null = a journal file in the search dir
    pruner: PrunerSpec = field(default_factory=PrunerSpec)
    trial: TrialSpec = field(default_factory=TrialSpec)
    ray: RaySpec = field(default_factory=RaySpec)


# what a resumed search may change: how it runs, not what it measures
RESUMABLE = ("n_trials", "max_concurrent", "time_budget_min", "trial", "ray", "rerun_seeds")


def search_file(name: str) -> Path:
    path = CONF_DIR / "search" / f"{name}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in (CONF_DIR / "search").glob("*.yaml")))
        raise FileNotFoundError(f"no search space conf/search/{name}.yaml; known: {known} "
                                f"(fix: SPACE=<one of them>, or write conf/search/{name}.yaml)")
    return path


def load_spec(source: Path | DictConfig | dict, dotlist: list[str] = ()) -> DictConfig:
    """The spec file (or a saved search.yaml) on the schema, with ``key=value`` changes; checked."""
    base = OmegaConf.structured(SearchSpec)
    body = OmegaConf.load(source) if isinstance(source, Path) else OmegaConf.create(source)
    try:
        spec = OmegaConf.merge(base, body, OmegaConf.from_dotlist(list(dotlist)))
        OmegaConf.to_object(spec)        # every MISSING and type error now
    except Exception as e:  # noqa: BLE001  (OmegaConf's errors name the key)
        raise ValueError(f"search settings: {str(e).splitlines()[0]} (fix: see conf/search/ and uwrl/tune/space.py)") from None
    check(spec)
    return spec


def check(spec: DictConfig) -> None:
    if spec.direction not in ("minimize", "maximize"):
        raise ValueError(f"search direction must be minimize or maximize (got {spec.direction})")
    if not spec.params:
        raise ValueError("the search has no params (fix: list keys with a Hydra sweep expression under params:)")
    if spec.n_trials < 1 or spec.max_concurrent < 1:
        raise ValueError("search n_trials and max_concurrent must be >= 1")
    if spec.pruner.name not in PRUNERS:
        raise ValueError(f"unknown pruner '{spec.pruner.name}'; known: {', '.join(PRUNERS)} (fix: pruner.name=median)")
    if not (CONF_DIR / "exp" / f"{spec.exp}.yaml").is_file():
        raise ValueError(f"unknown exp '{spec.exp}' (fix: exp=<a name in conf/exp/>)")
    distributions(spec)


def distributions(spec: DictConfig) -> dict:
    """``params`` as Optuna distributions (a group key is refused: a search tunes keys)."""
    import optuna.distributions as od
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.types import ChoiceSweep, IntervalSweep, RangeSweep

    parser = OverridesParser.create()
    out = {}
    for key, expr in spec.params.items():
        if (CONF_DIR / key.split(".")[0]).is_dir() and "." not in key:
            raise ValueError(f"search param '{key}' is a config group; a search tunes keys "
                             f"(fix: one experiment per choice of {key}, or tune a key such as {key}.lr)")
        try:
            value = parser.parse_overrides([f"{key}={expr}"])[0].value()
        except Exception as e:  # noqa: BLE001
            raise ValueError(f"search param {key}: cannot read '{expr}' ({str(e).splitlines()[0]}) "
                             f"(fix: interval(a,b), tag(log,interval(a,b)), choice(a,b,...) or range(a,b,step))") from None
        log = "log" in getattr(value, "tags", set())
        if isinstance(value, IntervalSweep):
            lo, hi = value.start, value.end
            ints = "int" in value.tags        # Hydra reads interval bounds as floats
            out[key] = od.IntDistribution(lo, hi, log=log) if ints else od.FloatDistribution(float(lo), float(hi), log=log)
        elif isinstance(value, ChoiceSweep):
            out[key] = od.CategoricalDistribution(list(value.list))
        elif isinstance(value, RangeSweep):
            values = list(_range(value.start, value.stop, value.step))
            if all(isinstance(v, int) for v in values):
                out[key] = od.IntDistribution(values[0], values[-1], step=int(value.step))
            else:
                out[key] = od.FloatDistribution(values[0], values[-1], step=float(value.step))
        else:
            raise ValueError(f"search param {key}={expr} is a single value (fix: move it to overrides:, "
                             f"or give a range: interval(a,b) / choice(a,b))")
    return out


def _range(start, stop, step):
    v = start
    while (step > 0 and v < stop) or (step < 0 and v > stop):
        yield v
        v += step


def as_override(key: str, value: Any) -> str:
    """``key=value`` as the train command reads it."""
    if isinstance(value, bool):
        return f"{key}={str(value).lower()}"
    if isinstance(value, float):
        return f"{key}={value!r}"
    return f"{key}={value}"


def make_pruner(p) -> Any:
    import optuna

    return PRUNERS[p.name](p, optuna.pruners)


PRUNERS = {
    "median": lambda p, op: op.MedianPruner(n_startup_trials=p.n_startup_trials, n_warmup_steps=p.warmup_frames),
    "successive_halving": lambda p, op: op.SuccessiveHalvingPruner(
        min_resource=p.min_frames or "auto", reduction_factor=p.reduction_factor),
    "threshold": lambda p, op: op.ThresholdPruner(lower=p.lower, upper=p.upper, n_warmup_steps=p.warmup_frames),
    "none": lambda p, op: op.NopPruner(),
}
