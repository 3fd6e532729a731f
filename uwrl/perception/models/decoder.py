"""Hourglass depth decoder over the ResNet18 features (Monodepth2's DepthDecoder layout):
five up-stages of widths 256-128-64-32-16, each ``conv3×3+ELU → upsample → concat skip →
conv3×3+ELU``, and a sigmoid head at each requested scale (scale s at 1/2^s of the input).

Upsampling goes to the skip's exact size (then to the input size at the last stage), so
inputs need not be multiples of 32.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = ["ConvELU", "DepthDecoder"]


class ConvELU(nn.Module):
    def __init__(self, cin: int, cout: int):
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, 3, padding=1, padding_mode="reflect")
        self.act = nn.ELU(inplace=True)

    def forward(self, x: Tensor) -> Tensor:
        return self.act(self.conv(x))


class DepthDecoder(nn.Module):
    def __init__(self, num_ch_enc=(64, 64, 128, 256, 512), scales=(0, 1, 2), out_channels: int = 1,
                 num_ch_dec=(16, 32, 64, 128, 256)):
        super().__init__()
        self.scales = tuple(scales)
        self.up0 = nn.ModuleList()
        self.up1 = nn.ModuleList()
        for i in range(5):                       # index i = stage producing resolution 1/2^i
            cin = num_ch_enc[-1] if i == 4 else num_ch_dec[i + 1]
            self.up0.append(ConvELU(cin, num_ch_dec[i]))
            skip = num_ch_enc[i - 1] if i > 0 else 0
            self.up1.append(ConvELU(num_ch_dec[i] + skip, num_ch_dec[i]))
        self.heads = nn.ModuleDict({str(s): nn.Conv2d(num_ch_dec[s], out_channels, 3, padding=1, padding_mode="reflect")
                                    for s in self.scales})

    def forward(self, features: list[Tensor], out_size: tuple[int, int]) -> list[Tensor]:
        """Sigmoid maps, one per scale in ``self.scales`` order (finest first)."""
        out: dict[int, Tensor] = {}
        x = features[-1]
        for i in range(4, -1, -1):
            x = self.up0[i](x)
            size = tuple(features[i - 1].shape[-2:]) if i > 0 else tuple(out_size)
            x = F.interpolate(x, size=size, mode="nearest")
            if i > 0:
                x = torch.cat([x, features[i - 1]], 1)
            x = self.up1[i](x)
            if str(i) in self.heads:
                out[i] = torch.sigmoid(self.heads[str(i)](x))
        return [out[s] for s in self.scales]
