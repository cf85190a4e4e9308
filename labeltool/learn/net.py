"""The learned proposer's network: a compact U-Net-like encoder-decoder (pure torch).

Input ``(N, C, H, W)`` float at the work size (320x240 by default): RGB scaled to
``[-1, 1]``, the pixel's x and y position in ``[-1, 1]`` (which side of the frame it is on,
so left and right tools can be told apart), and optionally the difference to the video's
temporal-median background (see :mod:`labeltool.learn.features`). Output ``(N, 3, H, W)``
logits for background, left tool and right tool.

Architecture: a 3x3 stem at half resolution, then depthwise-separable blocks down to 1/16
with dilated convolutions at the bottom (a receptive field of most of the frame, which the
left/right decision needs), and a decoder that upsamples (nearest neighbour: the 3x3
convolution after it smooths, and its backward pass costs a fraction of bilinear's on a CPU)
and merges the skip connection of each level. The head predicts the three class logits plus
``full_res`` refinement features at half resolution (and, with ``tips``, two tip heatmap
logits); they are upsampled bilinearly and a 1x1 convolution adds a correction from a thin
full-resolution branch (one 3x3 convolution of the input), so jaws a few pixels wide keep
their outline and tips their place without any wide feature map at the input resolution.
About 60k parameters; a 320x240 frame costs about 15 ms on one core.
Training and inference run in ``channels_last`` memory order (15-25 % faster on a CPU).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

N_CLASSES = 3  # background, left, right
CLASS_OF_TOOL = {"left": 1, "right": 2}


@dataclass(frozen=True)
class NetConfig:
    """What builds the network; stored with the weights."""

    in_channels: int = 5            # RGB + x, y (+ 1 with the background channel)
    widths: tuple[int, int, int, int] = (16, 32, 64, 96)
    full_res: int = 8               # channels of the full-resolution edge branch (0: none)
    tips: int = 0                   # tip heatmap channels (2: left, right; 0: tips from the masks)

    def to_dict(self) -> dict:
        return {**asdict(self), "widths": list(self.widths)}

    @classmethod
    def from_dict(cls, d: dict) -> NetConfig:
        return cls(in_channels=int(d["in_channels"]), widths=tuple(int(w) for w in d["widths"]),
                   full_res=int(d.get("full_res", 0)), tips=int(d.get("tips", 0)))


def _conv_bn(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


def _sep(cin: int, cout: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    """Depthwise 3x3 (optionally strided or dilated) then pointwise 1x1, each with BN + ReLU."""
    return nn.Sequential(
        nn.Conv2d(cin, cin, 3, stride, padding=dilation, dilation=dilation, groups=cin, bias=False),
        nn.BatchNorm2d(cin), nn.ReLU(inplace=True),
        nn.Conv2d(cin, cout, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
    )


class ToolNet(nn.Module):
    """Encoder-decoder segmenter: ``forward(x) -> logits`` at the input size: the three class
    logits, then ``config.tips`` tip heatmap logits (left, right; a spatial softmax over each
    is where that tool's tip is, see :mod:`labeltool.learn.tips`)."""

    def __init__(self, config: NetConfig = NetConfig()) -> None:
        super().__init__()
        self.config = config
        w0, w1, w2, w3 = config.widths
        self.enc1 = nn.Sequential(_conv_bn(config.in_channels, w0, 2), _conv_bn(w0, w0))          # 1/2
        self.enc2 = nn.Sequential(_sep(w0, w1, 2), _sep(w1, w1))                                  # 1/4
        self.enc3 = nn.Sequential(_sep(w1, w2, 2), _sep(w2, w2))                                  # 1/8
        self.enc4 = nn.Sequential(_sep(w2, w3, 2), _sep(w3, w3, dilation=2), _sep(w3, w3, dilation=4))  # 1/16
        self.dec3 = _sep(w3 + w2, w2)
        self.dec2 = _sep(w2 + w1, w1)
        self.dec1 = _sep(w1 + w0, w0)
        out = N_CLASSES + config.tips
        self.head = nn.Conv2d(w0, out + config.full_res, 1)
        if config.full_res:  # thin parts (jaws) and tips need the input resolution, not half of it
            self.full = nn.Sequential(nn.Conv2d(config.in_channels, config.full_res, 3, 1, 1), nn.ReLU(inplace=True))
            self.fuse = nn.Conv2d(2 * config.full_res + out, out, 1)

    @staticmethod
    def _up(x: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
        return F.interpolate(x, size=like.shape[-2:], mode="nearest")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        a = self.enc1(x)
        b = self.enc2(a)
        c = self.enc3(b)
        d = self.enc4(c)
        c = self.dec3(torch.cat([self._up(d, c), c], 1))
        b = self.dec2(torch.cat([self._up(c, b), b], 1))
        a = self.dec1(torch.cat([self._up(b, a), a], 1))
        h = F.interpolate(self.head(a), size=x.shape[-2:], mode="bilinear", align_corners=False)
        if not self.config.full_res:
            return h[:, :N_CLASSES + self.config.tips]
        return h[:, :N_CLASSES + self.config.tips] + self.fuse(torch.cat([h, self.full(x)], 1))


def fused_for_inference(net: ToolNet) -> ToolNet:
    """A copy of ``net`` in eval mode with every BatchNorm folded into the convolution before it.

    The same outputs (to float rounding), one operation less per layer; ``channels_last``.
    The copy is for inference only (its state dict no longer matches :class:`NetConfig`).
    """
    import copy

    from torch.nn.utils.fusion import fuse_conv_bn_eval

    fused = copy.deepcopy(net).eval()
    for module in fused.modules():
        if not isinstance(module, nn.Sequential):
            continue
        for i in range(len(module) - 1):
            conv, bn = module[i], module[i + 1]
            if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                module[i], module[i + 1] = fuse_conv_bn_eval(conv, bn), nn.Identity()
    return fused.to(memory_format=torch.channels_last)


def count_parameters(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())
