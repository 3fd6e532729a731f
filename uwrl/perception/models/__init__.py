"""Perception networks (plain ``nn.Module``s, no torchvision): the shared ResNet18 encoder,
GeoNet (seed 000), the MonoDepth-style stereo baseline, seed 003's supervised depth net and
WPNet, seed 001's transmission CNN. ``MODELS`` maps each declared model's name to its class (read from
the registry, so a model declared later is in it too)."""
from collections.abc import Mapping

from uwrl.registry import PERCEPTION

from .base import PerceptionNet, perception_model
from .geonet import DepthNet, GeoNet, PoseNet, disp_to_depth
from .monodepth import Monodepth, stereo_disp_to_depth
from .resnet import BasicBlock, ResNet18Encoder
from .settings import GeoNetSettings, MonodepthSettings, SupervisedDepthSettings, TransmissionCNNSettings
from .supervised_depth import SupervisedDepthNet
from .transmission import TransmissionCNN
from .wpnet import WPNet, WPNetSettings



class _DeclaredModels(Mapping):
    def _all(self) -> dict[str, type[PerceptionNet]]:
        return {e.name: e.builder for e in PERCEPTION.entries()
                if isinstance(e.builder, type) and issubclass(e.builder, PerceptionNet)}

    def __getitem__(self, name: str) -> type[PerceptionNet]:
        return self._all()[name]

    def __iter__(self):
        return iter(self._all())

    def __len__(self) -> int:
        return len(self._all())


MODELS: Mapping[str, type[PerceptionNet]] = _DeclaredModels()

__all__ = ["MODELS", "PerceptionNet", "perception_model", "ResNet18Encoder", "BasicBlock", "DepthNet", "PoseNet", "GeoNet",
           "disp_to_depth", "Monodepth", "stereo_disp_to_depth", "SupervisedDepthNet", "TransmissionCNN",
           "GeoNetSettings", "MonodepthSettings", "SupervisedDepthSettings", "TransmissionCNNSettings",
           "WPNet", "WPNetSettings"]
