"""Where the networks run: the root config's ``device`` (auto | cpu | cuda | cuda:N). Envs and
replay buffers stay on the CPU; an algorithm that declares ``device=True`` in its registry entry
moves its networks and each sampled batch to the device. The raycast renderer renders there too
with ``sim.raycast_backend=torch`` (``sim.raycast_device``, the run's device by default)."""
from __future__ import annotations

import re

import torch

__all__ = ["is_device_name", "resolve_device"]


def is_device_name(name: str) -> bool:
    return isinstance(name, str) and re.fullmatch(r"auto|cpu|cuda(:\d+)?", name) is not None


def resolve_device(name: str) -> torch.device:
    """``auto``: cuda when torch sees a GPU, else cpu. Asking for cuda without one is a one-line error."""
    if not is_device_name(name):
        raise ValueError(f"device must be auto, cpu, cuda or cuda:N (got {name!r}) (fix: device=cpu)")
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda"):
        if not torch.cuda.is_available():
            raise ValueError(f"device={name}, but this torch ({torch.__version__}) sees no CUDA GPU (fix: device=cpu or device=auto)")
        if ":" in name and int(name.split(":")[1]) >= torch.cuda.device_count():
            raise ValueError(f"device={name}, but torch sees {torch.cuda.device_count()} CUDA GPU(s) (fix: device=cuda:0)")
    if name == "cuda":       # with its index: TorchRL's collector copies a policy whose device differs from the one it is given
        return torch.device("cuda", torch.cuda.current_device())
    return torch.device(name)
