"""Training, evaluation and ONNX export of the five planar grasp networks of the paper's Table I
(GG-CNN, GG-CNN2, GR-ConvNet, SE-ResUNet, FCG-Net) on the dataset `pmsgp dataset` writes.

Modules:
- `data`: the dataset (Jacquard's layout), the harness's input tensor, targets, augmentation.
- `models`: the five networks and their losses, by name.
- `metric`: the rectangle IoU/angle accuracy as the public GR-ConvNet/GG-CNN code computes it.
- `train`, `accuracy`, `export`: the command-line entry points (`python -m pmsgp_train.NAME`).
"""

SIZE = 224
"""Input side of every network, the harness's `grconvnet-onnx` format (src/detect/grconvnet.rs)."""

WIDTH_SCALE = 150.0
"""Width map unit in pixels: the target is clip(opening, 0, 150) / 150 and the harness decodes
the width output times 150 (GG-CNN's normalisation, which GR-ConvNet's post-processing assumes)."""
