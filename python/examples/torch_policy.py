"""A PyTorch policy: the committed GR-ConvNet run through scripts/train's model code (not ONNX
Runtime), its top grasp chosen as the harness's detector chooses it, scored in a trial.

Needs torch and the training package's pins (scripts/train/setup.sh makes .venv-train; install
pmsgp there with `.venv-train/bin/pip install .`). Run from the repository root:
    .venv-train/bin/python python/examples/torch_policy.py [OUT]
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

import pmsgp

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts/train"))
from pmsgp_train import SIZE, data, models, planner  # noqa: E402
from pmsgp_train.from_onnx import build_from_onnx  # noqa: E402

NET = build_from_onnx("grconvnet", ROOT / "assets/models/grconvnet.onnx")


def grconvnet(obs: pmsgp.Observation) -> pmsgp.ImageGrasp | None:
    """The home view's centre square, resized to the network's 224 px, as the harness's
    quality-argmax baseline feeds it; the top grasp at the planner's threshold, mapped back."""
    view = obs.render()
    h, w = view.depth.shape
    side = min(h, w)
    x0, y0 = (w - side) // 2, (h - side) // 2
    rgb = data.resize_rgb(view.rgb[y0 : y0 + side, x0 : x0 + side], SIZE)
    depth = data.resize_depth(view.depth[y0 : y0 + side, x0 : x0 + side], SIZE)
    with torch.no_grad():
        maps = NET(torch.from_numpy(data.input_tensor(rgb, depth))[None])
    g = planner.top_grasp(*(m[0, 0].numpy() for m in maps))
    if g is None:
        return None
    s = side / SIZE
    return pmsgp.ImageGrasp(x0 + g.x * s, y0 + g.y * s, g.w * s, g.theta, height=g.h * s, quality=g.quality)


def main(out: str = "out/torch-example") -> None:
    torch.set_num_threads(1)
    scene = pmsgp.Scene("scenes/mid-clutter.toml", seed=0, objects=4)
    m = pmsgp.run(scene, pmsgp.Policy(grconvnet, name="grconvnet-torch"), trials=1, out=out, renderer="cpu")
    gsr = m["gsr_paper"]
    print(f"grconvnet-torch: GSR {gsr['value']:.1%} ({gsr['k']}/{gsr['n']}), {m['attempts']} attempts, files in {m['out']}")


if __name__ == "__main__":
    main(*sys.argv[1:])
