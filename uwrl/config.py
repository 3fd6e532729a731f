"""Structured-config schemas, derived from the registries: every component declares its schema
in its registry entry (uwrl.registry), and each group's YAML file extends it, so a typo'd key or a
wrong type fails when Hydra composes the config, and ``validate`` runs each schema's checks.

Schemas live in Hydra's ConfigStore under ``schema/<group>/<name>``; ``conf/<group>/<name>.yaml``
starts with ``defaults: [/schema/<group>/<name>@_here_, _self_]``. An algorithm's node also
brings its trainer (the ``trainer=`` its entry declares), so an experiment names only the algorithm.
"""
from __future__ import annotations

import dataclasses
import importlib
from dataclasses import dataclass
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf, open_dict

import uwrl.components  # noqa: F401  (fills the registries)
from uwrl.checks import require
from uwrl.device import resolve_device
from uwrl.paths import CONF_DIR, plugin_conf_dirs, plugin_modules
from uwrl.registry import GROUP_REGISTRIES
from uwrl.schemas import schema_of, schemas  # noqa: F401  (schema_of: for the config's users)
from uwrl.sim.randomize import DomainRandomization


@dataclass
class RootConfig:
    exp_name: str = "default"             # the chosen experiment (conf/exp/<name>.yaml): set on composition
    seed: int = 0
    threads: int = 0                      # torch/render threads; 0 = auto: the idle cores, shared with other uwrl jobs (uwrl.threads; 1 in a sweep job)
    resume: Optional[str] = None          # a run directory to continue
    device: str = "cpu"                   # where the networks run: cpu | cuda | cuda:N | auto (cuda when there is one); envs step on the CPU
    sim: Any = MISSING
    task: Any = MISSING
    perception: Any = MISSING
    algo: Any = MISSING
    trainer: Any = MISSING
    logger: Any = MISSING
    dataset: Any = None                   # a perception dataset (conf/dataset/); null = none
    randomize: Any = None                 # domain randomisation (conf/randomize/); none = off

    def __post_init__(self) -> None:
        require(0 <= self.seed < 1_000_000, f"seed must be in the train range 0..999999 (got {self.seed})")
        require(self.threads >= 0, f"threads must be >= 0 (got {self.threads}) (fix: threads=1, or 0 for the idle cores)")
        resolve_device(self.device)       # a bad name, or cuda on a machine without one: one line with the fix



def register_schemas() -> None:
    """Store every schema in Hydra's ConfigStore (again after a component is declared late)."""
    cs = ConfigStore.instance()
    cs.store(group="schema", name="root", node=RootConfig)
    cs.store(group="schema/randomize", name="domain", node=DomainRandomization)
    for group, items in schemas().items():
        for name, node in items.items():
            trainer = GROUP_REGISTRIES["algo"].entry(name).info.get("trainer") if group == "algo" else None
            if trainer is None:
                cs.store(group=f"schema/{group}", name=name, node=node)
                continue
            # the algorithm's own fields, plus its trainer chosen for the whole config
            cs.store(group="schema/algo_fields", name=name, node=node)
            cs.store(group=f"schema/{group}", name=name,
                     node={"defaults": [f"/schema/algo_fields/{name}@_here_", {"/trainer@_global_.trainer": trainer}, "_self_"]})


def validate(cfg: DictConfig) -> Any:
    """Instantiate every schema (running its checks); returns the typed object tree."""
    for group in schemas():
        node = cfg.get(group)
        schema = schema_of(group, node) if node is not None else None
        if schema is not None:
            extra = set(node.keys()) - {f.name for f in dataclasses.fields(schema)}
            if extra:
                raise ValueError(f"unknown key(s) {', '.join(f'{group}.{k}' for k in sorted(extra))} "
                                 f"for {group} '{node.name}' (fix: check the spelling against conf/{group}/{node.name}.yaml)")
    algo = GROUP_REGISTRIES["algo"].entry(cfg.algo.name)
    want = algo.info.get("trainer")
    if want is not None and cfg.trainer.name != want:
        raise ValueError(f"algo {cfg.algo.name} is trained by trainer={want}, not trainer={cfg.trainer.name} "
                         f"(fix: drop the trainer= override; the algorithm chooses its trainer)")
    return OmegaConf.to_object(cfg)


def name_experiment(cfg: DictConfig, choice: Optional[str]) -> DictConfig:
    """``exp_name`` is the chosen experiment's file name unless set explicitly (resolved now, so
    the run directory, config.yaml and every record agree)."""
    if choice and cfg.get("exp_name") in (None, "default"):
        with open_dict(cfg):
            cfg.exp_name = choice
    return cfg


def search_path_override() -> list[str]:
    """``hydra.searchpath=[...]`` for the plugins' config trees (none: nothing to add)."""
    dirs = plugin_conf_dirs()
    return [f"hydra.searchpath=[{','.join(f'file://{d}' for d in dirs)}]"] if dirs else []


def compose_config(overrides: list[str] | tuple[str, ...] = ()) -> DictConfig:
    """The config that ``make train`` would run for ``overrides`` (Hydra's compose API)."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=[*search_path_override(), *overrides], return_hydra_config=True)
    choice = cfg.hydra.runtime.choices.get("exp")
    with open_dict(cfg):
        del cfg["hydra"]
    return name_experiment(cfg, choice)


# ``exp_name`` in conf/config.yaml: the chosen experiment, "default" without one
OmegaConf.register_new_resolver("uwrl_experiment", lambda choice: choice or "default", replace=True)
for _plugin in plugin_modules():     # components declared outside uwrl (uwrl.paths)
    importlib.import_module(_plugin)
register_schemas()
