"""The five planar grasp networks of the paper's Table I, written from the layer tables in
shared/research/architectures.md (public code: dougsm/ggcnn, skumra/robotic-grasping,
BIT-robot-group/SE-ResUNet, clee-jaist/QFAAP for FCG-Net), and their losses, by name.

Every network takes N x 4 x 224 x 224 ([depth, R, G, B]) and returns the four maps
(pos, cos 2theta, sin 2theta, width), each N x 1 x 224 x 224.

Deviations from the public code, all deliberate:
- GG-CNN's layers (kept unchanged) give 228 x 228 at a 224 input (they were sized for 300);
  its output is centre-cropped to the input's side (2 pixels off each border at 224).
- SE-ResUNet's `conv6` (a 9x9 transposed conv, 82,976 parameters) and FCG-Net's `res0` and
  `up3` (239,424 parameters) are defined by the public code but never called in `forward`;
  they are left out, so parameter counts are the public totals minus those.
- Head dropout draws its masks from an explicit `torch.Generator` (`set_dropout_generator`)
  instead of torch's global RNG, so a training run, and a resumed one, repeat exactly. It is
  the same inverted elementwise dropout as `nn.Dropout`; it is off in eval mode and in export.
- Initialisation, as the public code (Xavier-uniform conv weights, PyTorch's default uniform
  for biases and linear layers, BN at 1 and 0), is redone from an explicit generator
  (`init_weights`) for the same reason. FCG-Net's Xavier init is QFAAP's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Literal

import torch
import torch.nn.functional as F
from torch import nn

Maps = tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]
LossName = Literal["mse", "smooth_l1"]


# ---- shared pieces --------------------------------------------------------------------------


class HeadDropout(nn.Module):
    """Inverted elementwise dropout whose masks come from `self.generator` (set by the trainer)
    so that no global RNG state is involved; identity in eval mode."""

    def __init__(self, p: float) -> None:
        super().__init__()
        self.p = p
        self.generator: torch.Generator | None = None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p <= 0.0:
            return x
        keep = torch.rand(x.shape, generator=self.generator, device=x.device, dtype=x.dtype) >= self.p
        return x * keep.to(x.dtype) / (1.0 - self.p)


class Heads(nn.Module):
    """The four output convolutions, each behind its own dropout as in GR-ConvNet."""

    def __init__(self, channels: int, kernel: int, padding: int = 0, dropout: float = 0.0) -> None:
        super().__init__()
        self.pos_output = nn.Conv2d(channels, 1, kernel, padding=padding)
        self.cos_output = nn.Conv2d(channels, 1, kernel, padding=padding)
        self.sin_output = nn.Conv2d(channels, 1, kernel, padding=padding)
        self.width_output = nn.Conv2d(channels, 1, kernel, padding=padding)
        self.drop = nn.ModuleList(HeadDropout(dropout) for _ in range(4))

    def forward(self, x: torch.Tensor) -> Maps:
        return (
            self.pos_output(self.drop[0](x)),
            self.cos_output(self.drop[1](x)),
            self.sin_output(self.drop[2](x)),
            self.width_output(self.drop[3](x)),
        )


class Mish(nn.Module):
    """x tanh(softplus(x)), written out so opset 17 exports it (ONNX's Mish op is opset 18).

    Exported through exp alone: with n = e^x, tanh(log(1 + n)) = t / (t + 2) where t = n (n + 2).
    ONNX Runtime's CPU `Softplus` is a scalar loop; its `Exp` is vectorised. Measured on this
    project's AVX-512 machine (one thread, a 1 x 32 x 224 x 224 tensor): 21.0 ms as softplus and
    tanh, 1.75 ms so, and `Softplus` was 29 % of an FCG-Net forward. Past x = 20 (torch's own
    softplus threshold) the factor is 1 to float precision, so the exponent is clamped there
    and never overflows. The two forms agree to float rounding (tests/test_models.py); training
    keeps torch's form.
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if torch.onnx.is_in_onnx_export():
            n = torch.exp(torch.clamp(x, max=20.0))
            t = n * (n + 2.0)
            return x * t / (t + 2.0)
        return x * torch.tanh(F.softplus(x))


class ResidualBlock(nn.Module):
    """GR-ConvNet's block: conv-BN-ReLU-conv-BN plus the input, no ReLU after the sum."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c, c, 3, padding=1)
        self.bn1 = nn.BatchNorm2d(c)
        self.conv2 = nn.Conv2d(c, c, 3, padding=1)
        self.bn2 = nn.BatchNorm2d(c)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.bn1(self.conv1(x)))
        return self.bn2(self.conv2(y)) + x


class Stem(nn.Module):
    """GR-ConvNet's conv1-conv3 (9x9 s1, 4x4 s2, 4x4 s2, each with BN), shared by three nets;
    `activation` is ReLU for GR-ConvNet and SE-ResUNet, Mish for FCG-Net. Returns the 112 and
    the 56 feature maps, since SE-ResUNet skips from both."""

    def __init__(self, cin: int, c: int, activation: Callable[[], nn.Module]) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(cin, c, 9, stride=1, padding=4)
        self.bn1 = nn.BatchNorm2d(c)
        self.conv2 = nn.Conv2d(c, 2 * c, 4, stride=2, padding=1)
        self.bn2 = nn.BatchNorm2d(2 * c)
        self.conv3 = nn.Conv2d(2 * c, 4 * c, 4, stride=2, padding=1)
        self.bn3 = nn.BatchNorm2d(4 * c)
        self.act = activation()

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = self.act(self.bn1(self.conv1(x)))
        x112 = self.act(self.bn2(self.conv2(x)))
        return x112, self.act(self.bn3(self.conv3(x112)))


# ---- GG-CNN ---------------------------------------------------------------------------------


class GGCNN(nn.Module):
    """GG-CNN (ggcnn models/ggcnn.py): three strided convs, three transposed convs, ReLU after
    each, linear 2x2 heads, no BN. Output centre-cropped to the input side (228 -> 224)."""

    def __init__(self, cin: int = 4) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(cin, 32, 9, stride=3, padding=3)
        self.conv2 = nn.Conv2d(32, 16, 5, stride=2, padding=2)
        self.conv3 = nn.Conv2d(16, 8, 3, stride=2, padding=1)
        self.convt1 = nn.ConvTranspose2d(8, 8, 3, stride=2, padding=1, output_padding=1)
        self.convt2 = nn.ConvTranspose2d(8, 16, 5, stride=2, padding=2, output_padding=1)
        self.convt3 = nn.ConvTranspose2d(16, 32, 9, stride=3, padding=3, output_padding=1)
        self.heads = Heads(32, 2)

    def forward(self, x: torch.Tensor) -> Maps:
        h, w = x.shape[-2:]
        y = F.relu(self.conv1(x))
        y = F.relu(self.conv2(y))
        y = F.relu(self.conv3(y))
        y = F.relu(self.convt1(y))
        y = F.relu(self.convt2(y))
        y = F.relu(self.convt3(y))
        maps = self.heads(y)
        top = (maps[0].shape[-2] - h) // 2
        left = (maps[0].shape[-1] - w) // 2
        return tuple(m[..., top : top + h, left : left + w] for m in maps)  # type: ignore[return-value]


# ---- GG-CNN2 --------------------------------------------------------------------------------


class GGCNN2(nn.Module):
    """GG-CNN2 (ggcnn models/ggcnn2.py, defaults filter_sizes [16, 16, 32, 16], l3_k_size 5,
    dilations [2, 4]): two pooled conv pairs, two dilated convs, two bilinear x2 upsamplings
    (align_corners, as nn.UpsamplingBilinear2d), 1x1 heads."""

    def __init__(self, cin: int = 4) -> None:
        super().__init__()
        self.features = nn.Sequential(
            nn.Conv2d(cin, 16, 11, padding=5),
            nn.ReLU(inplace=True),
            nn.Conv2d(16, 16, 5, padding=2),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(2, stride=2),
            nn.Conv2d(16, 16, 5, padding=2),
            nn.ReLU(inplace=True),
            nn.Conv2d(16, 16, 5, padding=2),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(2, stride=2),
            nn.Conv2d(16, 32, 5, dilation=2, padding=4),
            nn.ReLU(inplace=True),
            nn.Conv2d(32, 32, 5, dilation=4, padding=8),
            nn.ReLU(inplace=True),
            nn.UpsamplingBilinear2d(scale_factor=2),
            nn.Conv2d(32, 16, 3, padding=1),
            nn.ReLU(inplace=True),
            nn.UpsamplingBilinear2d(scale_factor=2),
            nn.Conv2d(16, 16, 3, padding=1),
            nn.ReLU(inplace=True),
        )
        self.heads = Heads(16, 1)

    def forward(self, x: torch.Tensor) -> Maps:
        return self.heads(self.features(x))


# ---- GR-ConvNet -----------------------------------------------------------------------------


class GRConvNet(nn.Module):
    """GR-ConvNet v3 (robotic-grasping grconvnet3.py, channel_size 32): stem, five residual
    blocks at 56, three transposed convs back to 225, 2x2 heads to 224."""

    def __init__(self, cin: int = 4, c: int = 32, dropout: float = 0.1) -> None:
        super().__init__()
        self.stem = Stem(cin, c, lambda: nn.ReLU(inplace=True))
        self.res = nn.Sequential(*(ResidualBlock(4 * c) for _ in range(5)))
        self.conv4 = nn.ConvTranspose2d(4 * c, 2 * c, 4, stride=2, padding=1, output_padding=1)
        self.bn4 = nn.BatchNorm2d(2 * c)
        self.conv5 = nn.ConvTranspose2d(2 * c, c, 4, stride=2, padding=2, output_padding=1)
        self.bn5 = nn.BatchNorm2d(c)
        self.conv6 = nn.ConvTranspose2d(c, c, 9, stride=1, padding=4)
        self.heads = Heads(c, 2, dropout=dropout)

    def forward(self, x: torch.Tensor) -> Maps:
        _, y = self.stem(x)
        y = self.res(y)
        y = F.relu(self.bn4(self.conv4(y)))
        y = F.relu(self.bn5(self.conv5(y)))
        return self.heads(self.conv6(y))


# ---- SE-ResUNet -----------------------------------------------------------------------------


class SqueezeExcite(nn.Module):
    """Channel attention: global average, c -> c/16 -> c without biases, sigmoid scale."""

    def __init__(self, c: int, reduction: int = 16) -> None:
        super().__init__()
        self.fc1 = nn.Linear(c, c // reduction, bias=False)
        self.fc2 = nn.Linear(c // reduction, c, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        s = x.mean(dim=(2, 3))
        s = torch.sigmoid(self.fc2(F.relu(self.fc1(s))))
        return x * s[:, :, None, None]


class SEBottleneck(nn.Module):
    """The repo's modified SE bottleneck (no x4 expansion): 1x1-3x3-1x1 without biases, BN after
    each, SE, identity sum, ReLU."""

    def __init__(self, c: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c, c, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(c)
        self.conv2 = nn.Conv2d(c, c, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(c)
        self.conv3 = nn.Conv2d(c, c, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(c)
        self.se = SqueezeExcite(c)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.bn1(self.conv1(x)))
        y = F.relu(self.bn2(self.conv2(y)))
        y = self.se(self.bn3(self.conv3(y)))
        return F.relu(y + x)


class DoubleConv(nn.Module):
    """Two [3x3 conv (with bias, as the repo's), BN, ReLU]."""

    def __init__(self, cin: int, cout: int, mid: int | None = None) -> None:
        super().__init__()
        mid = mid or cout
        self.body = nn.Sequential(
            nn.Conv2d(cin, mid, 3, padding=1),
            nn.BatchNorm2d(mid),
            nn.ReLU(inplace=True),
            nn.Conv2d(mid, cout, 3, padding=1),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x)


class Down(nn.Module):
    def __init__(self, cin: int, cout: int) -> None:
        super().__init__()
        self.conv = DoubleConv(cin, cout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(F.max_pool2d(x, 2))


class Up(nn.Module):
    """The repo's `Up`: bilinear x2 (align_corners) of both the decoder input and the skip, pad
    the input to the skip's size, concatenate [skip, input], DoubleConv with mid = in / 2. The
    skip's upsampling is what makes each decoder stage twice its skip's resolution."""

    def __init__(self, cin: int, cout: int) -> None:
        super().__init__()
        self.conv = DoubleConv(cin, cout, cin // 2)

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=True)
        skip = F.interpolate(skip, scale_factor=2.0, mode="bilinear", align_corners=True)
        dy, dx = skip.shape[2] - x.shape[2], skip.shape[3] - x.shape[3]
        if dy or dx:
            x = F.pad(x, [dx // 2, dx - dx // 2, dy // 2, dy - dy // 2])
        return self.conv(torch.cat([skip, x], dim=1))


class SEResUNet(nn.Module):
    """SE-ResUNet (BIT-robot-group/SE-ResUNet senetgrasp.py `SEResUNet`). `seres2` and `seres3`
    are used twice each (encoder and decoder) with shared weights, as in the repo. Its unused
    `conv6` is left out."""

    def __init__(self, cin: int = 4, c: int = 32, dropout: float = 0.1) -> None:
        super().__init__()
        self.stem = Stem(cin, c, lambda: nn.ReLU(inplace=True))
        self.seres1 = SEBottleneck(64)
        self.seres2 = SEBottleneck(128)
        self.seres3 = SEBottleneck(256)
        self.seres4 = SEBottleneck(512)
        self.down1 = Down(128, 256)
        self.down2 = Down(256, 512)
        self.up1 = Up(1024, 256)
        self.up2 = Up(512, 128)
        self.up3 = Up(256, 64)
        self.up4 = Up(128, 32)
        self.heads = Heads(c, 3, padding=1, dropout=dropout)

    def forward(self, x: torch.Tensor) -> Maps:
        x0, x1 = self.stem(x)  # 64 @ 112, 128 @ 56
        y = self.seres2(x1)
        x2 = self.down1(y)  # 256 @ 28
        y = self.seres3(x2)
        x3 = self.down2(y)  # 512 @ 14
        y = self.seres4(x3)
        y = self.seres3(self.up1(y, x3))  # 256 @ 28
        y = self.seres2(self.up2(y, x2))  # 128 @ 56
        y = self.seres1(self.up3(y, x1))  # 64 @ 112
        y = self.up4(y, x0)  # 32 @ 224
        return self.heads(y)


# ---- FCG-Net --------------------------------------------------------------------------------


class BasicConv(nn.Module):
    """Conv without bias (same padding), BN, Mish."""

    def __init__(self, cin: int, cout: int, k: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, k, padding=k // 2, bias=False)
        self.bn = nn.BatchNorm2d(cout)
        self.act = Mish()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.bn(self.conv(x)))


class CSPBlock(nn.Module):
    """QFAAP's `Resblock_body(128, 64)` (YOLOv4-tiny's cross-stage-partial block): 3x3 to 64,
    the second half through two 3x3 convs, their concatenation through a 1x1, concatenated with
    the first 64, so 128 in and 128 out. Its MaxPool is never used and left out (no weights)."""

    def __init__(self, cin: int = 128, c: int = 64) -> None:
        super().__init__()
        self.c = c
        self.conv1 = BasicConv(cin, c, 3)
        self.conv2 = BasicConv(c // 2, c // 2, 3)
        self.conv3 = BasicConv(c // 2, c // 2, 3)
        self.conv4 = BasicConv(c, c, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        route = self.conv1(x)
        half = route[:, self.c // 2 :]
        r1 = self.conv2(half)
        y = self.conv4(torch.cat([self.conv3(r1), r1], dim=1))
        return torch.cat([route, y], dim=1)


class Lateral(nn.Module):
    """QFAAP's `Upsample`: 1x1 conv without bias, BN, LeakyReLU 0.1, nearest x2."""

    def __init__(self, cin: int, cout: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, 1, bias=False)
        self.bn = nn.BatchNorm2d(cout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.leaky_relu(self.bn(self.conv(x)), 0.1)
        return F.interpolate(y, scale_factor=2.0, mode="nearest")


class FCGNet(nn.Module):
    """FCG-Net / CPS-ResNet as QFAAP implements it (inference/models/fcgnet.py): Mish stem, one
    CSP block applied five times with the same weights, five GR-ConvNet residual blocks with a
    long skip from the first, a transposed-conv decoder with two nearest-upsampled laterals,
    2x2 heads. Its unused `res0` and `up3` are left out."""

    def __init__(self, cin: int = 4, c: int = 32, dropout: float = 0.1) -> None:
        super().__init__()
        self.stem = Stem(cin, c, Mish)
        self.csp = CSPBlock(4 * c, 2 * c)
        self.res = nn.ModuleList(ResidualBlock(4 * c) for _ in range(5))
        self.up1 = Lateral(4 * c, 2 * c)
        self.up2 = Lateral(2 * c, c)
        self.conv0 = nn.Conv2d(c, c, 2, padding=1)
        self.conv4 = nn.ConvTranspose2d(4 * c, 2 * c, 3, stride=2, padding=1, output_padding=1)
        self.bn4 = nn.BatchNorm2d(2 * c)
        self.conv5 = nn.ConvTranspose2d(2 * c, c, 4, stride=2, padding=1, output_padding=1)
        self.bn5 = nn.BatchNorm2d(c)
        self.conv6 = nn.ConvTranspose2d(c, c, 9, stride=1, padding=4)
        self.act = Mish()
        self.heads = Heads(c, 2, dropout=dropout)

    def forward(self, x: torch.Tensor) -> Maps:
        _, y = self.stem(x)  # 128 @ 56
        for _ in range(5):
            y = self.csp(y)
        y = self.res[0](y)
        route0 = y
        for block in self.res[1:]:
            y = block(y)
        y = route0 + y
        y = self.act(self.bn4(self.conv4(y))) + self.up1(y)  # 64 @ 112
        lateral = self.conv0(self.up2(y))  # 32 @ 225
        y = self.act(self.bn5(self.conv5(y)))  # 32 @ 225
        y = self.conv6(y) + lateral
        return self.heads(y)


# ---- registry -------------------------------------------------------------------------------


@dataclass(frozen=True)
class ArchSpec:
    """A network by name: how to build it (from its head dropout and, where its public code has
    one, its channel size), its loss (as its public training code), the head dropout its public
    training uses, its parameter count at the default channel size (architectures.md minus
    unused modules), which the tests check, and that channel size (None: the public code has
    no such argument)."""

    name: str
    build: Callable[[float, int | None], nn.Module]
    loss: LossName
    dropout: float
    params: int
    channels: int | None = None


ARCHS: dict[str, ArchSpec] = {
    "ggcnn": ArchSpec("ggcnn", lambda p, c: GGCNN(), "mse", 0.0, 70_196),
    "ggcnn2": ArchSpec("ggcnn2", lambda p, c: GGCNN2(), "mse", 0.0, 72_484),
    # robotic-grasping's `--channel-size` (default 32); its public trained models include 16.
    "grconvnet": ArchSpec("grconvnet", lambda p, c: GRConvNet(c=c or 32, dropout=p), "smooth_l1", 0.1, 1_900_900, 32),
    "se-resunet": ArchSpec("se-resunet", lambda p, c: SEResUNet(dropout=p), "smooth_l1", 0.1, 16_404_260 - 82_976),
    "fcgnet": ArchSpec("fcgnet", lambda p, c: FCGNet(dropout=p), "smooth_l1", 0.1, 2_194_180 - 239_424),
}


class Downscaled(nn.Module):
    """A network run at a lower input resolution inside the 224 contract: the 224 x 224 input
    average-pooled by `factor` (an area downsample, what a camera of 1/factor the resolution would
    see), the network at 224 / factor, and its four maps upsampled bilinearly back to the input's
    side, so the loss, the decoders and the harness see 224 x 224 maps as from any other network
    (the width map stays in 224-pixel units: the loss teaches it there). The CPU lever "input
    resolution" of issue 28 (scripts/train/README.md, "Input resolution"): a 112 input costs FCG-Net
    and SE-ResUNet a fifth of a 224 training step. The wrapped network's weights are the same
    tensors `build` draws for it unwrapped (the wrapper has none), under the prefix `net.`."""

    def __init__(self, net: nn.Module, factor: int) -> None:
        super().__init__()
        self.net = net
        self.factor = factor

    def forward(self, x: torch.Tensor) -> Maps:
        side = x.shape[-2:]
        maps = self.net(F.avg_pool2d(x, self.factor))
        return tuple(F.interpolate(m, size=side, mode="bilinear", align_corners=False) for m in maps)  # type: ignore[return-value]


INPUT_SIZES = (224, 112)
"""The input sides a network may be trained at (`build`'s `input_size`): the contract's 224 and
its half. Smaller ones leave FCG-Net's and SE-ResUNet's deepest maps under 7 x 7."""


def build(
    name: str,
    seed: int = 0,
    dropout: float | None = None,
    channels: int | None = None,
    input_size: int | None = None,
) -> nn.Module:
    """The named network, initialised from `seed` alone. `dropout` None = the public default;
    `channels` None = the public default channel size, else a size for a network whose public
    code takes one (GR-ConvNet), a ValueError for the others; `input_size` None (or 224) = the
    published 224 input, 112 = the network at half resolution inside the 224 contract
    ([`Downscaled`]), a ValueError for any other side."""
    spec = ARCHS[name]
    if channels is not None and (spec.channels is None or channels < 1):
        raise ValueError(f"{name}: no channel size to set" if spec.channels is None else f"channel size {channels}")
    if input_size is not None and input_size not in INPUT_SIZES:
        raise ValueError(f"input size {input_size}: one of {', '.join(map(str, INPUT_SIZES))}")
    model = spec.build(spec.dropout if dropout is None else dropout, channels)
    if input_size not in (None, 224):
        model = Downscaled(model, 224 // input_size)
    init_weights(model, torch.Generator().manual_seed(seed))
    return model


def build_from_recipe(recipe: dict[str, object], seed: int = 0) -> nn.Module:
    """The network a recipe (a checkpoint's `recipe` dict, or `dataclasses.asdict` of one) names:
    its arch, head dropout, channel size and input size, freshly initialised from `seed`. The one
    place a saved recipe becomes a module, so export, prediction and the cards build what the
    training built."""
    return build(
        str(recipe["arch"]),
        seed=seed,
        dropout=recipe.get("dropout"),  # type: ignore[arg-type]
        channels=recipe.get("channels"),  # type: ignore[arg-type]
        input_size=recipe.get("input_size"),  # type: ignore[arg-type]
    )


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def init_weights(model: nn.Module, generator: torch.Generator) -> None:
    """The public initialisation drawn from `generator`: Xavier-uniform conv and transposed-conv
    weights (gain 1), biases and linear weights uniform in +-1/sqrt(fan_in) (PyTorch's default,
    which the public code leaves in place), BN weight 1 and bias 0."""
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
                nn.init.xavier_uniform_(m.weight, gain=1.0, generator=generator)
                if m.bias is not None:
                    # PyTorch's fan-in for both: weight.size(1) x kernel area.
                    fan_in = m.weight.shape[1] * math.prod(m.weight.shape[2:])
                    b = 1.0 / math.sqrt(fan_in)
                    m.bias.uniform_(-b, b, generator=generator)
            elif isinstance(m, nn.Linear):
                b = 1.0 / math.sqrt(m.weight.shape[1])
                m.weight.uniform_(-b, b, generator=generator)
                if m.bias is not None:
                    m.bias.uniform_(-b, b, generator=generator)
            elif isinstance(m, nn.BatchNorm2d):
                m.reset_parameters()


def set_dropout_generator(model: nn.Module, generator: torch.Generator | None) -> None:
    for m in model.modules():
        if isinstance(m, HeadDropout):
            m.generator = generator


REGRESSIONS = ("all", "grasps")


def loss_fn(name: LossName, pred: Maps, target: torch.Tensor, regression: str = "all") -> torch.Tensor:
    """Sum over the four maps of the per-map mean loss, as the public `compute_loss`; with a
    fifth target channel (the loss weight: 0 on pixels of objects the labels never tried), the
    mean is over the weighted pixels only, so an untried object is not taught as ungraspable.

    `regression` says where the angle (cos, sin) and width maps are taught. "all" is the public
    code: every weighted pixel, with angle 0 and width 0 outside the grasp rectangles. On labels
    as sparse as the harness's (positives cover about 2 % of a view's pixels, where Cornell's
    cover most of each object) that target is nearly everywhere cos 1, sin 0, width 0, and the
    networks learned exactly that: angle errors on the positives no better than a constant
    guess, widths at two thirds of the labels' (scripts/train/README.md, "Where the angle and
    width are taught"). "grasps": the angle and width losses are means over the pixels inside a
    positive rectangle (pos target 1, weight > 0), the only pixels where a grasp has an angle
    and a width and the only ones the decoders read them at (the quality peak); the quality
    loss stays over every weighted pixel. A batch without a positive pixel teaches only quality."""
    if regression not in REGRESSIONS:
        raise ValueError(f"regression {regression!r}: one of {', '.join(REGRESSIONS)}")
    f = F.mse_loss if name == "mse" else F.smooth_l1_loss
    if regression == "all" and target.shape[1] < 5:
        return sum(f(p, target[:, i : i + 1]) for i, p in enumerate(pred))  # type: ignore[return-value]
    w = target[:, 4:5] if target.shape[1] >= 5 else torch.ones_like(target[:, :1])
    grasp = w * (target[:, 0:1] > 0.5) if regression == "grasps" else w
    n, n_grasp = w.sum().clamp_min(1.0), grasp.sum().clamp_min(1.0)
    return sum(  # type: ignore[return-value]
        (f(p, target[:, i : i + 1], reduction="none") * (w if i == 0 else grasp)).sum() / (n if i == 0 else n_grasp)
        for i, p in enumerate(pred)
    )
