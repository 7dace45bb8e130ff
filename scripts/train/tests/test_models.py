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
