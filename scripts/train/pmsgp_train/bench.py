"""The cost of one training step per network and CPU lever, in milliseconds per sample, so the
levers the recipes use are chosen by measurement (scripts/train/README.md's table).

    python -m pmsgp_train.bench [--archs ggcnn,grconvnet] [--steps 3] [--batch 8] [--threads 2]
        [--input-sizes 224,112]

A step is what train.train_epoch does (forward under the lever's autocast, the loss in fp32,
backward, Adam) on random input at 224 x 224; the first step is a warm-up and not counted; the
median of the others is reported. Levers: fp32; channels-last; bf16 autocast; both; and for
GR-ConvNet the same at its 16-channel published variant; each at every `--input-sizes` side
(models.Downscaled: the 224 input pooled to it, the maps upsampled back, the loss at 224).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from typing import Sequence

import torch

from . import models

LEVERS = {
    "fp32": (False, False),
    "channels-last": (True, False),
    "bf16": (False, True),
    "channels-last+bf16": (True, True),
}


def step_ms(
    arch: str, channels: int | None, channels_last: bool, bf16: bool, batch: int, steps: int, input_size: int = 224
) -> float:
    """Median milliseconds per sample of `steps` training steps after one warm-up."""
    model = models.build(arch, channels=channels, input_size=input_size)
    layout = torch.channels_last if channels_last else torch.contiguous_format
    model = model.to(memory_format=layout).train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    g = torch.Generator().manual_seed(0)
    x = torch.randn(batch, 4, 224, 224, generator=g).contiguous(memory_format=layout)
    y = torch.rand(batch, 5, 224, 224, generator=g)
    times = []
    for k in range(steps + 1):
        t0 = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            out = model(x)
        loss = models.loss_fn(models.ARCHS[arch].loss, tuple(o.float() for o in out), y, "grasps")
        opt.zero_grad()
        loss.backward()
        opt.step()
        if k:
            times.append((time.perf_counter() - t0) * 1000 / batch)
    return statistics.median(times)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pmsgp_train.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--archs", default=",".join(models.ARCHS))
    p.add_argument("--levers", default=",".join(LEVERS))
    p.add_argument("--steps", type=int, default=3)
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--threads", type=int)
    p.add_argument("--input-sizes", default="224", help="comma-separated input sides (models.INPUT_SIZES)")
    a = p.parse_args(argv)
    if a.threads:
        torch.set_num_threads(a.threads)
    sizes = [int(s) for s in a.input_sizes.split(",")]
    print(f"arch,channels,input,lever,ms_per_sample  (torch {torch.__version__}, {torch.get_num_threads()} threads, batch {a.batch})")
    for arch in a.archs.split(","):
        variants = [None] + ([16] if models.ARCHS[arch].channels else [])
        for channels in variants:
            for size in sizes:
                for lever in a.levers.split(","):
                    cl, bf16 = LEVERS[lever]
                    ms = step_ms(arch, channels, cl, bf16, a.batch, a.steps, size)
                    print(f"{arch},{channels or models.ARCHS[arch].channels or '-'},{size},{lever},{ms:.0f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
