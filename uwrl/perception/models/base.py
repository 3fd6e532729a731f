"""What every perception network tells its checkpoint and its users."""
from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

from torch import Tensor, nn

from uwrl.registry import PERCEPTION

__all__ = ["PerceptionNet", "perception_model"]


def perception_model(name: str, settings: type):
    """Declare a perception network once: its ``perception=<name>`` key and its settings dataclass
    (the config schema). Everything that lists models (the config group, the checkpoint loader, the
    trainer) reads the registry."""
    def deco(cls):
        cls.name, cls.settings_cls = name, settings
        return PERCEPTION.register(name, schema=settings)(cls)

    return deco


class PerceptionNet(nn.Module):
    """Base of the registered perception models.

    * ``name``: the ``perception=<name>`` key; ``settings_cls``: its settings dataclass.
    * ``output_kind`` / ``output_units``: ``depth`` in ``m`` or ``transmission`` in ``1`` (image maps
      the observation path carries), or another kind (``waypoint``) a policy runs itself.
    * ``monocular``: depth known only up to scale (a fixed scale factor goes in the checkpoint).
    * ``compute_loss(**batch) -> (loss, {name: float})`` for the trainer, ``predict(rgb01, **camera)``
      for the user: (B, 3, H, W) RGB in [0, 1] → (B, 1, H, W) in ``output_units``
      (a monocular model's depth before its scale factor).
    """

    name: ClassVar[str] = ""
    settings_cls: ClassVar[type] = object
    output_kind: ClassVar[str] = "depth"
    output_units: ClassVar[str] = "m"
    monocular: ClassVar[bool] = False
    camera_keys: ClassVar[tuple[str, ...]] = ()   # what ``predict`` needs from the checkpoint's camera
    dataset_mode: ClassVar[str] = "frame"         # what a training sample is: frame | triplet | stereo
    trained_by: ClassVar[str] = ""                # the experiment that trains it (perception.checkpoint=latest)
    title: ClassVar[str] = ""                     # its row in the tables
    supervision: ClassVar[str] = ""               # what it learns from
    min_train_side: ClassVar[int] = 1             # px each way the training images need at least

    def __init__(self, settings: Any = None):
        super().__init__()
        self.settings = settings if settings is not None else self.settings_cls()

    # normalisation of [0, 1] RGB (stored in the checkpoint for other users)
    def input_normalisation(self) -> dict[str, Any]:
        s = self.settings
        mean, std = float(getattr(s, "norm_mean", 0.0)), float(getattr(s, "norm_std", 1.0))
        return {"range": [0.0, 1.0], "mean": [mean] * 3, "std": [std] * 3, "layout": "B3HW RGB float32"}

    def normalise(self, rgb01: Tensor) -> Tensor:
        s = self.settings
        return (rgb01 - getattr(s, "norm_mean", 0.0)) / getattr(s, "norm_std", 1.0)

    def input_size(self) -> list[int] | None:
        """[height, width] the model was trained at (None: any size)."""
        s = self.settings
        return [int(s.height), int(s.width)] if hasattr(s, "height") else None

    def settings_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self.settings)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    @classmethod
    def describe(cls, settings: dict) -> tuple[str, str, str]:
        """(row key, title, supervision) of a model trained with ``settings`` (a variant has its own)."""
        return cls.name, cls.title, cls.supervision

    # training (uwrl.train.perception)
    def loss_inputs(self, batch: dict, *, seed: int, trainer: Any) -> dict[str, Any]:
        """The keyword arguments of ``training_loss`` from a collated dataset batch."""
        raise NotImplementedError(f"perception={self.name} declares no training batch (fix: define loss_inputs)")

    def training_loss(self, **inputs: Any) -> tuple[Tensor, dict]:
        return self.compute_loss(**inputs)

    def sample_dataset(self, ds: Any) -> Any:
        """The training / scoring samples made from a frame dataset (default: its frames as they are)."""
        return ds

    def evaluate_batches(self, batches: Any) -> dict[str, float]:
        """Metrics over collated batches, for a model whose output is no image map (the trainer scores
        depth and transmission maps itself)."""
        raise NotImplementedError(f"perception={self.name} has no metrics of its own (fix: define evaluate_batches)")

    def training_settings(self, trainer: Any) -> dict[str, Any]:
        """Trainer settings of this model worth printing beside its figures."""
        return {}
