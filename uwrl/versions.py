"""Installed versions of the packages a result depends on: every run and dataset records them."""
from __future__ import annotations

import platform
from importlib import metadata

PACKAGES = ("uwrl", "torch", "torchrl", "tensordict", "gymnasium", "numpy", "pybullet", "mcap", "rerun-sdk",
            "hydra-core", "opencv-python-headless", "zstandard")


def package_versions(names=PACKAGES) -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out
