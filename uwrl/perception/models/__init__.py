"""Perception networks (plain ``nn.Module``s, no torchvision): the shared ResNet18 encoder,
GeoNet (seed 000), the MonoDepth-style stereo baseline, seed 003's supervised depth net and
seed 001's transmission CNN. ``MODELS`` maps each registry key to its class."""
from .base import PerceptionNet
from .geonet import DepthNet, GeoNet, PoseNet, disp_to_depth
from .monodepth import Monodepth, stereo_disp_to_depth
from .resnet import BasicBlock, ResNet18Encoder
from .settings import GeoNetSettings, MonodepthSettings, SupervisedDepthSettings, TransmissionCNNSettings
from .supervised_depth import SupervisedDepthNet
from .transmission import TransmissionCNN

MODELS: dict[str, type[PerceptionNet]] = {m.name: m for m in (GeoNet, Monodepth, SupervisedDepthNet, TransmissionCNN)}

__all__ = ["MODELS", "PerceptionNet", "ResNet18Encoder", "BasicBlock", "DepthNet", "PoseNet", "GeoNet",
           "disp_to_depth", "Monodepth", "stereo_disp_to_depth", "SupervisedDepthNet", "TransmissionCNN",
           "GeoNetSettings", "MonodepthSettings", "SupervisedDepthSettings", "TransmissionCNNSettings"]
