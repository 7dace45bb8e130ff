"""Every network's parameter count (architectures.md minus unused modules) and output shape."""

from __future__ import annotations

import pytest
import torch

from pmsgp_train import models

# architectures.md, 4-channel input, and what its public code defines but never calls.
PUBLISHED = {
    "ggcnn": (70_196, 0),
    "ggcnn2": (72_484, 0),
    "grconvnet": (1_900_900, 0),
    "se-resunet": (16_404_260, 82_976),  # conv6
    "fcgnet": (2_194_180, 239_424),  # res0, up3
}


@pytest.mark.parametrize("name", sorted(models.ARCHS))
def test_parameter_count_and_output_shape(name: str) -> None:
    model = models.build(name).eval()
    total, unused = PUBLISHED[name]
    assert models.count_parameters(model) == total - unused == models.ARCHS[name].params
    with torch.no_grad():
        out = model(torch.zeros(1, 4, 224, 224))
    assert len(out) == 4
    assert all(tuple(o.shape) == (1, 1, 224, 224) for o in out)


def test_losses_follow_the_public_code() -> None:
    assert {n: s.loss for n, s in models.ARCHS.items()} == {
        "ggcnn": "mse",
        "ggcnn2": "mse",
        "grconvnet": "smooth_l1",
        "se-resunet": "smooth_l1",
        "fcgnet": "smooth_l1",
    }
    pred = tuple(torch.full((1, 1, 2, 2), 3.0) for _ in range(4))
    target = torch.zeros(1, 4, 2, 2)
    assert models.loss_fn("mse", pred, target).item() == pytest.approx(4 * 9.0)
    assert models.loss_fn("smooth_l1", pred, target).item() == pytest.approx(4 * 2.5)


def test_grasps_regression_teaches_angle_and_width_only_inside_positive_rectangles() -> None:
    # 4 x 4 maps: a positive rectangle on the left two columns, a pixel left out (weight 0).
    target = torch.zeros(1, 5, 4, 4)
    target[:, 0, :, :2] = 1.0  # pos
    target[:, 1] = 1.0  # cos 2a: 1 outside, as the public targets
    target[:, 1, :, :2] = -1.0  # a = 90 degrees inside
    target[:, 3, :, :2] = 0.4  # width
    target[:, 4] = 1.0
    target[:, 4, 0, 0] = 0.0
    right = tuple(target[:, i : i + 1].clone() for i in range(4))
    for r in models.REGRESSIONS:
        assert models.loss_fn("mse", right, target, r).item() == 0.0
    # Angle and width wrong outside the rectangle: taught by "all" only.
    outside = [p.clone() for p in right]
    outside[1][..., 3] = -1.0
    outside[3][..., 3] = 0.9
    assert models.loss_fn("mse", tuple(outside), target, "grasps").item() == 0.0
    assert models.loss_fn("mse", tuple(outside), target, "all").item() > 0.0
    # Wrong inside: a mean over the 7 weighted positive pixels, not over all 15 weighted ones.
    inside = [p.clone() for p in right]
    inside[3][0, 0, 1, 0] = 0.4 + 0.7
    assert models.loss_fn("mse", tuple(inside), target, "grasps").item() == pytest.approx(0.49 / 7)
    assert models.loss_fn("mse", tuple(inside), target, "all").item() == pytest.approx(0.49 / 15)
    # Quality is taught everywhere it is weighted, in both.
    quality = [p.clone() for p in right]
    quality[0][..., 3] = 1.0
    for r in models.REGRESSIONS:
        assert models.loss_fn("mse", tuple(quality), target, r).item() == pytest.approx(4 / 15)
    # A batch without a positive pixel teaches only quality; a bad name is refused.
    empty = target.clone()
    empty[:, 0] = 0.0
    anything = (torch.zeros(1, 1, 4, 4),) + tuple(torch.rand(1, 1, 4, 4, generator=torch.Generator().manual_seed(0)) for _ in range(3))
    assert models.loss_fn("mse", anything, empty, "grasps").item() == 0.0
    with pytest.raises(ValueError, match="regression"):
        models.loss_fn("mse", right, target, "positives")


def test_ggcnn_keeps_its_228_layers_and_crops_the_centre() -> None:
    model = models.build("ggcnn").eval()
    seen = {}
    model.heads.pos_output.register_forward_hook(lambda m, i, o: seen.setdefault("raw", o))
    with torch.no_grad():
        pos = model(torch.randn(1, 4, 224, 224, generator=torch.Generator().manual_seed(0)))[0]
    assert seen["raw"].shape[-1] == 228
    torch.testing.assert_close(pos, seen["raw"][..., 2:226, 2:226])


def test_initialisation_depends_on_the_seed_alone() -> None:
    torch.manual_seed(123)  # global RNG state must not matter
    a = models.build("grconvnet", seed=5).state_dict()
    torch.manual_seed(456)
    b = models.build("grconvnet", seed=5).state_dict()
    c = models.build("grconvnet", seed=6).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not torch.equal(a["stem.conv1.weight"], c["stem.conv1.weight"])


def test_head_dropout_uses_its_generator_and_is_off_in_eval() -> None:
    model = models.build("grconvnet")
    x = torch.randn(2, 4, 224, 224, generator=torch.Generator().manual_seed(1))
    model.train()
    outs = []
    for _ in range(2):
        models.set_dropout_generator(model, torch.Generator().manual_seed(9))
        with torch.no_grad():
            outs.append(model(x)[0])
    torch.testing.assert_close(outs[0], outs[1], rtol=0, atol=0)
    model.eval()
    with torch.no_grad():
        e1, e2 = model(x)[0], model(x)[0]
    torch.testing.assert_close(e1, e2, rtol=0, atol=0)


def test_grconvnet_takes_its_public_channel_size_and_the_others_refuse_one() -> None:
    # Convolutions scale with the square of the channel size: the 16-channel network has about
    # a quarter of the 32-channel one's parameters, and the same outputs.
    small = models.build("grconvnet", channels=16).eval()
    n = models.count_parameters(small)
    assert 0.24 < n / models.ARCHS["grconvnet"].params < 0.27, n
    with torch.no_grad():
        out = small(torch.zeros(1, 4, 224, 224))
    assert all(tuple(o.shape) == (1, 1, 224, 224) for o in out)
    assert models.count_parameters(models.build("grconvnet", channels=32)) == models.ARCHS["grconvnet"].params
    with pytest.raises(ValueError, match="no channel size"):
        models.build("ggcnn", channels=16)


@pytest.mark.parametrize("name", ["ggcnn", "fcgnet", "se-resunet"])
def test_a_network_at_112_keeps_the_224_contract_and_the_weights_its_seed_draws(name: str) -> None:
    # At 112 the network sees the input average-pooled 2x2 and its maps come back at 224: the
    # same output shapes as every other network, the same weights as the unwrapped network
    # drawn from the same seed (the wrapper adds none), and what it computes is the unwrapped
    # network on the pooled input, upsampled.
    small, full = models.build(name, seed=4, input_size=112).eval(), models.build(name, seed=4).eval()
    assert models.count_parameters(small) == models.count_parameters(full)
    for (k, a), (k0, b) in zip(small.state_dict().items(), full.state_dict().items()):
        assert k == f"net.{k0}" and torch.equal(a, b), k
    x = torch.rand(1, 4, 224, 224, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        out = small(x)
        inner = full(torch.nn.functional.avg_pool2d(x, 2))
    assert all(tuple(o.shape) == (1, 1, 224, 224) for o in out)
    assert all(tuple(o.shape) == (1, 1, 112, 112) for o in inner)
    for o, i in zip(out, inner):
        # Half-pixel bilinear, as ONNX's Resize (linear, half_pixel) exports it: not nearest,
        # not corner-aligned.
        up = torch.nn.functional.interpolate(i, size=(224, 224), mode="bilinear", align_corners=False)
        assert torch.allclose(o, up, atol=1e-6)
        for other in ("nearest", "corners"):
            alt = (
                torch.nn.functional.interpolate(i, size=(224, 224), mode="nearest")
                if other == "nearest"
                else torch.nn.functional.interpolate(i, size=(224, 224), mode="bilinear", align_corners=True)
            )
            assert not torch.allclose(o, alt, atol=1e-6), other
    assert models.build_from_recipe({"arch": name, "input_size": 112}).state_dict().keys() == small.state_dict().keys()
    with pytest.raises(ValueError, match="input size 100"):
        models.build(name, input_size=100)


def test_mish_exports_without_softplus_and_agrees_with_torch() -> None:
    import io

    import numpy as np
    import onnx
    import onnxruntime as ort

    x = torch.cat([torch.linspace(-100.0, 100.0, 4001), torch.randn(4000) * 3]).reshape(1, 1, 1, -1)
    buf = io.BytesIO()
    torch.onnx.export(models.Mish(), (x,), buf, opset_version=17, dynamo=False)
    ops = {n.op_type for n in onnx.load_from_string(buf.getvalue()).graph.node}
    assert "Softplus" not in ops and "Exp" in ops
    session = ort.InferenceSession(buf.getvalue(), providers=["CPUExecutionProvider"])
    got = session.run(None, {session.get_inputs()[0].name: x.numpy()})[0]
    want = (x * torch.tanh(torch.nn.functional.softplus(x))).numpy()
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    # Training is torch's own form, untouched.
    assert torch.equal(models.Mish()(x), x * torch.tanh(torch.nn.functional.softplus(x)))
