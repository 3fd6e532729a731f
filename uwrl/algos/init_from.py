"""``algo.init_from=<run dir | latest:<exp>>``: a learning algorithm starts from another run's
trained network instead of a random one (e.g. DQN fine-tuning a DAgger student, whose logits
over the same discrete actions become Q's head). Only the weights move: the optimiser, the
replay, epsilon and the frame count start fresh. A resumed run restores its own checkpoint and
ignores this.

What loads into what (the same ``algo.network`` on both sides):

- a Q-network (``dqn``'s ``qnet``, ``dagger``'s student ``net``) from a ``dqn`` or ``dagger``
  run. A source that read fewer stacked frames than this run (a DAgger student with
  ``algo.frames=1``) gets zero weights on the older frames: the network computes what the
  source did from the newest frame, and learns to use the others. A single-head source into
  a dueling network fills the advantage stream with the head and the value stream's output
  with zeros: Q is the source's output minus its mean over actions, the greedy action unchanged.
- an actor-critic (``ppo``, ``a2c``) from an actor-critic run: policy and value networks.

Anything else (another network, action count, observation size or head width, a run without a
checkpoint) is a one-line error naming the difference and the fix.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import torch

OUTPUTS = Path("outputs")          # where ``latest:<exp>`` looks, as ``make train`` writes runs


@dataclass
class WeightsFrom:
    """What every algorithm's config node carries beside its own settings (uwrl.schemas)."""
    init_from: Optional[str] = None   # a run dir or latest:<exp>: start from that run's trained network


class InitFromError(ValueError):
    """A source that does not fit; the message names the difference and the fix."""


def resolve_run(text: str, outputs: Path = OUTPUTS) -> Path:
    """The run directory ``text`` names: a path, or ``latest:<exp>`` (the newest finished run of
    ``<exp>`` under ``outputs``, one with its metrics.json, not marked failed, with a checkpoint)."""
    from uwrl.train.status import is_finished

    text = str(text).strip()
    if text.startswith("latest:"):
        exp = text.partition(":")[2].strip()
        if not exp:
            raise InitFromError(f"algo.init_from={text} names no experiment (fix: algo.init_from=latest:<exp>)")
        runs = sorted(p for p in (Path(outputs) / exp).glob("*")
                      if is_finished(p) and (p / "checkpoints" / "last.pt").is_file())
        if not runs:
            raise InitFromError(f"algo.init_from={text}: {Path(outputs) / exp} has no finished run with a checkpoint "
                                f"(fix: make train EXP={exp}, or algo.init_from=<run dir>)")
        return runs[-1]
    run = Path(text).expanduser()
    if not (run / "checkpoints" / "last.pt").is_file():
        raise InitFromError(f"algo.init_from={text}: no checkpoint at {run / 'checkpoints' / 'last.pt'} "
                            f"(fix: a run directory of a learning run, or algo.init_from=latest:<exp>)")
    return run


def _source_algo(run: Path) -> dict:
    from omegaconf import OmegaConf

    p = run / "config.yaml"
    return dict(OmegaConf.to_container(OmegaConf.load(p).get("algo", {}), resolve=True)) if p.is_file() else {}


def _q_state(state: dict) -> Optional[dict]:
    """The QNetwork parameters in a checkpoint's algorithm state (dagger: ``net``; dqn: the loss's
    online value network, ``value_network_params.<wrappers>.<qnet key>``), or None."""
    if isinstance(state.get("net"), dict):
        return dict(state["net"])
    loss = state.get("loss")
    if isinstance(loss, dict):
        prefix = "value_network_params."
        out = {k[len(prefix):].split("module.")[-1]: v for k, v in loss.items() if k.startswith(prefix)}
        return out or None
    return None


def _role(key: str, s: tuple, d: tuple, first: str) -> tuple[str, str]:
    """What a parameter whose shape differs says about the two runs, and the fix."""
    obs = ("observation", "task.frame_stack, task.image_size and task.observation as the source's")
    if key == first or (key.endswith(".0.weight") and key.split(".")[0] in ("head", "adv", "value") and s[1] != d[1]):
        return obs                # the first layer's input, or the flattened image features after the torso
    if key.split(".")[0] in ("head", "adv") and key.split(".")[1] == "2" and s[0] != d[0]:
        return "action count", "the source's task (the same discrete actions)"
    if key.split(".")[0] in ("head", "adv", "value") and key.split(".")[1] == "0" and s[0] != d[0]:
        return "head width", f"algo.hidden={s[0]}, the source's"
    return "network size", "the same algo.network and task as the source's"


def map_q_state(src: dict, net: torch.nn.Module) -> tuple[dict, list[str]]:
    """``src`` (a QNetwork's state) fitted to ``net``: the frame widening and the single-head to
    dueling mapping of the module docstring; a shape that cannot be fitted raises InitFromError."""
    dst = net.state_dict()
    notes: list[str] = []
    src = dict(src)
    if "head.0.weight" in src and "adv.0.weight" in dst:          # single head -> dueling streams
        for i in ("0", "2"):
            src[f"adv.{i}.weight"], src[f"adv.{i}.bias"] = src[f"head.{i}.weight"], src[f"head.{i}.bias"]
        src["value.0.weight"], src["value.0.bias"] = src["head.0.weight"], src["head.0.bias"]
        src["value.2.weight"] = torch.zeros_like(dst["value.2.weight"])
        src["value.2.bias"] = torch.zeros_like(dst["value.2.bias"])
        for k in [k for k in src if k.startswith("head.")]:
            del src[k]
        notes.append("head -> dueling advantage stream (value output 0)")
    elif "adv.0.weight" in src and "head.0.weight" in dst:
        raise InitFromError("the source is a dueling network, this one has a single head (fix: algo.dueling=true)")
    keys = list(dst)
    missing = [k for k in keys if k not in src]
    if missing:
        raise InitFromError(f"the source network has no {missing[0]} (fix: the same algo.network as the source's)")
    first = keys[0]
    for k in keys:
        s, d = src[k].shape, dst[k].shape
        if s == d:
            continue
        if k == first and len(d) == 4 and s[0] == d[0] and s[2:] == d[2:] and s[1] < d[1]:
            # fewer stacked frames: the source's frames are the newest, the last of the stack;
            # channels after the frames (ArmCNN's two coordinate planes) keep their place at the end
            extra = int(getattr(net.torso, "coords", torch.zeros(1, 0)).shape[1])
            fs, fd = s[1] - extra, d[1] - extra
            w = torch.zeros(d, dtype=src[k].dtype)
            w[:, fd - fs:fd] = src[k][:, :fs]
            w[:, fd:] = src[k][:, fs:]
            src[k] = w
            notes.append(f"{fs} -> {fd} stacked frames (zero weights on the older {fd - fs})")
            continue
        what, fix = _role(k, tuple(s), tuple(d), first)
        raise InitFromError(f"{what} differs: {k} is {tuple(s)} in the source, {tuple(d)} here (fix: {fix})")
    return {k: src[k] for k in keys}, notes


def init_from(cfg, algo, run_dir: Optional[Path] = None) -> Optional[dict]:
    """Load ``cfg.algo.init_from``'s network into ``algo`` (nothing when unset); returns what was
    loaded (written to ``<run_dir>/init_from.json`` when a run directory is given)."""
    text = getattr(cfg.algo, "init_from", None)
    if text in (None, "", "null", "None"):
        return None
    name = cfg.algo.name
    prefix = f"algo.init_from={text}"
    run = resolve_run(text)
    state = torch.load(run / "checkpoints" / "last.pt", map_location="cpu", weights_only=False)
    algo_state = state.get("algo") if isinstance(state, dict) else None
    if not isinstance(algo_state, dict):
        raise InitFromError(f"{prefix}: {run / 'checkpoints' / 'last.pt'} is not a uwrl training checkpoint "
                            f"(fix: a run directory written by make train)")
    source = _source_algo(run)
    src_name, src_net = source.get("name", "?"), source.get("network")
    notes: list[str] = []
    net = getattr(algo, "qnet", None)
    net = getattr(algo, "net", None) if net is None else net
    if isinstance(net, torch.nn.Module) and hasattr(net, "torso"):
        q = _q_state(algo_state)
        if q is None:
            raise InitFromError(f"{prefix}: that run (algo={src_name}) holds no Q-network or student network "
                                f"(fix: a dqn or dagger run)")
        if src_net is not None and src_net != cfg.algo.network:
            raise InitFromError(f"{prefix}: the source's network is {src_net}, this run's {cfg.algo.network} "
                                f"(fix: algo.network={src_net})")
        try:
            weights, notes = map_q_state(q, net)
        except InitFromError as e:
            raise InitFromError(f"{prefix}: {e}") from None
        net.load_state_dict(weights)
        target = getattr(algo, "target", None)
        if hasattr(target, "init_"):                # the target network starts equal to the online one
            target.init_()
    elif hasattr(algo, "actor") and hasattr(algo, "value") and "policy" in algo_state:
        for mod, key in ((algo.actor, "policy"), (algo.value, "value")):
            dst = mod.state_dict()
            for k, v in algo_state[key].items():
                if k in dst and tuple(v.shape) != tuple(dst[k].shape):
                    raise InitFromError(f"{prefix}: {key} {k} is {tuple(v.shape)} in the source, {tuple(dst[k].shape)} here "
                                        f"(fix: the source's algo.hidden and task)")
            try:
                mod.load_state_dict(algo_state[key])
            except RuntimeError as e:
                raise InitFromError(f"{prefix}: {str(e).splitlines()[0]} (fix: the source's algo.hidden and algo.activation)") from None
    elif hasattr(algo, "actor") and hasattr(algo, "value"):
        raise InitFromError(f"{prefix}: that run (algo={src_name}) has no actor-critic networks (fix: a ppo or a2c run)")
    else:
        raise InitFromError(f"{prefix}: algo={name} has no network to start from a run (fix: drop algo.init_from)")
    info = {"init_from": str(text), "run": str(run), "algo": src_name, "network": src_net,
            "frames": int(state.get("frames", 0)), "mapping": notes}
    print(f"uwrl: {name} starts from {run} ({src_name}, {info['frames']} frames"
          + (f"; {'; '.join(notes)}" if notes else "") + ")", file=sys.stderr)
    if run_dir is not None:
        from uwrl.jsonio import dump_json

        dump_json(Path(run_dir) / "init_from.json", info, indent=2)
    return info
