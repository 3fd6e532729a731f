"""ResNet18 encoder written here (He et al. 2016; the layout of torchvision's ``resnet18``, no
torchvision): a 7×7/2 stem, a 3×3/2 max-pool, then BasicBlock stages ×[2, 2, 2, 2] of widths
64-128-256-512. ``forward`` returns the five feature maps the depth decoders use as skips:

    f0: 64 ch at 1/2, f1: 64 ch at 1/4, f2: 128 ch at 1/8, f3: 256 ch at 1/16, f4: 512 ch at 1/32.

Any input size works (odd sizes round up, as PyTorch's strided convolutions do). No classifier
head, no pretrained weights (none can be had here; the seeds' depth nets are trained from scratch
in uwrl).
"""
from __future__ import annotations

from torch import Tensor, nn

__all__ = ["BasicBlock", "ResNet18Encoder"]


def conv3x3(cin: int, cout: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False)


class BasicBlock(nn.Module):
    expansion = 1

    def __init__(self, cin: int, cout: int, stride: int = 1):
        super().__init__()
        self.conv1 = conv3x3(cin, cout, stride)
        self.bn1 = nn.BatchNorm2d(cout)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = conv3x3(cout, cout)
        self.bn2 = nn.BatchNorm2d(cout)
        self.downsample = None
        if stride != 1 or cin != cout:
            self.downsample = nn.Sequential(nn.Conv2d(cin, cout, 1, stride=stride, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x: Tensor) -> Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNet18Encoder(nn.Module):
    """ResNet18 feature pyramid; ``in_channels`` other than 3 for stacked frames or RGB-D."""

    def __init__(self, in_channels: int = 3, layers: tuple[int, ...] = (2, 2, 2, 2)):
        super().__init__()
        self.num_ch_enc = (64, 64, 128, 256, 512)
        self.conv1 = nn.Conv2d(in_channels, 64, 7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, stride=2, padding=1)
        cin = 64
        stages = []
        for i, (width, n) in enumerate(zip((64, 128, 256, 512), layers)):
            blocks = []
            for b in range(n):
                blocks.append(BasicBlock(cin, width, stride=2 if (b == 0 and i > 0) else 1))
                cin = width
            stages.append(nn.Sequential(*blocks))
        self.layer1, self.layer2, self.layer3, self.layer4 = stages
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)

    def forward(self, x: Tensor) -> list[Tensor]:
        f0 = self.relu(self.bn1(self.conv1(x)))
        f1 = self.layer1(self.maxpool(f0))
        f2 = self.layer2(f1)
        f3 = self.layer3(f2)
        f4 = self.layer4(f3)
        return [f0, f1, f2, f3, f4]
