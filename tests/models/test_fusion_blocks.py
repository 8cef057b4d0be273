"""The fusion blocks: sizes at C = 1280 against the specification, behaviour at small C."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from steerfuse.models import FUSION_BLOCKS, count_parameters
from steerfuse.models.fusion import build_block
from steerfuse.models.fusion.centre_tap import centre_tap_inference
from steerfuse.models.fusion.drfuser import LocalSelfAttention
from steerfuse.models.fusion.ramnet import ConvGRU
from steerfuse.models.fusion.safusion import DeformableAlign, cost_volume
from steerfuse.reports.paper import BLOCK_PARAMS

C = 1280
SMALL = 32  # divisible by every block's heads (4, 8) and reductions (16)


def _meta_block(name: str, **kwargs):
    with torch.device("meta"):
        return build_block(name, C, **kwargs)


def test_registry_names():
    assert set(FUSION_BLOCKS) == {
        "ours", "concat", "ramnet", "fpn", "efnet", "drfuser", "cmx", "renet", "safusion",
    }  # fmt: skip


@pytest.mark.parametrize("name", sorted(BLOCK_PARAMS))
def test_block_size_matches_specification(name):
    assert count_parameters(_meta_block(name)) == BLOCK_PARAMS[name]


def test_efnet_size():
    # 4 bias-free C->C convs + the FFN's two C<->2C linears = 8C^2; two input LayerNorms, the
    # FFN's LayerNorm, the FFN biases (EFNet's Mlp uses nn.Linear) and 4 temperatures
    expected = 8 * C * C + 2 * 2 * C + 2 * C + (2 * C + C) + 4
    n = count_parameters(_meta_block("efnet"))
    assert n == expected == 13_118_724
    assert abs(n - 13.11e6) / 13.11e6 < 1e-3  # the specification's "about 13.11M"


def test_concat_size():
    assert count_parameters(_meta_block("concat")) == 2 * C * C + C


@pytest.mark.parametrize("rank", [2, 4, 8, 16, 32])
def test_ours_size_per_rank(rank):
    expected = 2 * (C * rank + rank) + (2 * rank * rank + rank) + (2 * rank * C + C)
    assert count_parameters(_meta_block("ours", latent_rank=rank)) == expected
    block = build_block("ours", SMALL, latent_rank=rank)
    f = torch.randn(2, SMALL, 3, 4)
    assert block(f, torch.randn_like(f)).shape == f.shape


@pytest.mark.parametrize("name", sorted(FUSION_BLOCKS))
@pytest.mark.parametrize("grid", [(1, 1), (3, 5)], ids=["pooled", "grid"])
def test_forward_backward(name, grid):
    torch.manual_seed(0)
    block = build_block(name, SMALL, latent_rank=4)
    f_d = torch.randn(2, SMALL, *grid, requires_grad=True)
    f_e = torch.randn(2, SMALL, *grid, requires_grad=True)
    f_s = block(f_d, f_e)
    assert f_s.shape == f_d.shape
    assert torch.isfinite(f_s).all()
    (f_s * torch.randn_like(f_s)).sum().backward()
    assert f_d.grad.abs().sum() > 0 and f_e.grad.abs().sum() > 0
    for pname, p in block.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all(), pname
    assert any(p.grad.abs().sum() > 0 for p in block.parameters())


# the rows' tests export every block but RAMNet's at 1x1 and full width
@pytest.mark.parametrize(
    ("name", "grid"),
    [(name, (3, 5)) for name in sorted(FUSION_BLOCKS)] + [("ramnet", (1, 1))],
)
def test_onnx(name, grid, onnx_run, calibrate):
    torch.manual_seed(0)
    block = build_block(name, SMALL, latent_rank=4)
    f_d, f_e = torch.randn(2, SMALL, *grid), torch.randn(2, SMALL, *grid)
    calibrate(block, torch.randn(4, SMALL, *grid), torch.randn(4, SMALL, *grid))
    with torch.no_grad():
        expected = block(f_d, f_e).numpy()
    assert expected.std() > 1e-3  # a constant output would make the comparison vacuous
    np.testing.assert_allclose(onnx_run(block, (f_d, f_e)), expected, rtol=1e-4, atol=1e-4)


# --- closed-form and slow references ----------------------------------------------------


def test_ours_against_closed_form():
    torch.manual_seed(0)
    r = 4
    block = build_block("ours", SMALL, latent_rank=r)
    f_d, f_e = torch.randn(2, SMALL, 3, 5), torch.randn(2, SMALL, 3, 5)

    def conv(x, layer):
        return F.conv2d(x, layer.weight, layer.bias)

    r_d, r_e = conv(f_d, block.reduce_d), conv(f_e, block.reduce_e)
    attn = F.gelu(conv(torch.cat([r_d, r_e], 1), block.gate[0]))
    expected = conv(torch.cat([attn * r_d, attn * r_e], 1), block.expand)
    torch.testing.assert_close(block(f_d, f_e), expected)


def test_conv_gru_equations():
    torch.manual_seed(0)
    gru = ConvGRU(8)
    assert all(torch.equal(c.bias, torch.zeros(8)) for c in (gru.update, gru.reset, gru.candidate))
    w = gru.update.weight.reshape(8, -1)
    torch.testing.assert_close(w @ w.T, torch.eye(8), atol=1e-5, rtol=0)  # orthogonal rows
    x, h = torch.randn(1, 8, 4, 4), torch.randn(1, 8, 4, 4)
    z = torch.sigmoid(F.conv2d(torch.cat([x, h], 1), gru.update.weight, padding=2))
    q = torch.sigmoid(F.conv2d(torch.cat([x, h], 1), gru.reset.weight, padding=2))
    n = torch.tanh(F.conv2d(torch.cat([x, q * h], 1), gru.candidate.weight, padding=2))
    torch.testing.assert_close(gru(x, h), (1 - z) * h + z * n)


def test_conv_gru_training_on_points_matches_the_dense_convolution():
    # training on 1x1 maps uses the centre taps alone: same outputs, same gradients
    torch.manual_seed(0)
    gru = ConvGRU(8)
    for conv in (gru.update, gru.reset, gru.candidate):
        torch.nn.init.normal_(conv.bias)
    x, h = torch.randn(4, 8, 1, 1), torch.randn(4, 8, 1, 1)

    def dense(x, h):
        z = torch.sigmoid(
            gru.update._conv_forward(torch.cat([x, h], 1), gru.update.weight, gru.update.bias)
        )
        q = torch.sigmoid(
            gru.reset._conv_forward(torch.cat([x, h], 1), gru.reset.weight, gru.reset.bias)
        )
        n = torch.tanh(
            gru.candidate._conv_forward(
                torch.cat([x, q * h], 1), gru.candidate.weight, gru.candidate.bias
            )
        )
        return (1 - z) * h + z * n

    gru.train()
    fast = gru(x, h)
    fast.square().sum().backward()
    fast_grads = [p.grad.clone() for p in gru.parameters()]
    gru.zero_grad()
    expected = dense(x, h)
    expected.square().sum().backward()
    torch.testing.assert_close(fast, expected, atol=1e-6, rtol=1e-5)
    for got, want in zip(fast_grads, (p.grad for p in gru.parameters()), strict=True):
        torch.testing.assert_close(got, want, atol=1e-6, rtol=1e-5)
    off_centre = fast_grads[0].clone()
    off_centre[:, :, 2, 2] = 0
    assert torch.count_nonzero(off_centre) == 0
    gru.eval()  # eval outside centre_tap_inference(): dense (the exported graph, the counts)
    torch.testing.assert_close(gru(x, h), expected, atol=1e-6, rtol=1e-5)
    # larger maps always take the dense path
    gru.train()
    x4, h4 = torch.randn(1, 8, 3, 3), torch.randn(1, 8, 3, 3)
    torch.testing.assert_close(gru(x4, h4), dense(x4, h4))


def test_conv_gru_centre_taps_in_evaluation_only_when_asked():
    # evaluate / validation / robustness: the centre taps inside centre_tap_inference();
    # export and the FLOP count (outside it) run the dense convolution
    torch.manual_seed(0)
    gru = ConvGRU(8).eval()
    dense_calls = []
    for conv in (gru.update, gru.reset, gru.candidate):
        conv.forward = (lambda f: lambda x: dense_calls.append(1) or f(x))(conv.forward)
    x, h = torch.randn(4, 8, 1, 1), torch.randn(4, 8, 1, 1)
    with torch.inference_mode():
        expected = gru(x, h)
        assert len(dense_calls) == 3
        with centre_tap_inference():
            with centre_tap_inference():  # nests
                pass
            fast = gru(x, h)
        assert len(dense_calls) == 3
        again = gru(x, h)
    assert len(dense_calls) == 6
    torch.testing.assert_close(fast, expected, atol=1e-6, rtol=1e-5)
    torch.testing.assert_close(again, expected, atol=0, rtol=0)


def test_ramnet_state_order_and_carry():
    torch.manual_seed(0)
    block = build_block("ramnet", 8)
    f_d, f_e = torch.randn(1, 8, 2, 3), torch.randn(1, 8, 2, 3)
    h1 = block.gru_e(f_e, torch.zeros_like(f_e))
    torch.testing.assert_close(block(f_d, f_e), block.gru_d(f_d, h1))
    carried = torch.randn_like(f_e)
    torch.testing.assert_close(
        block(f_d, f_e, carried), block.gru_d(f_d, block.gru_e(f_e, carried))
    )


def test_local_self_attention_against_loop():
    torch.manual_seed(0)
    c, k = 6, 3
    sa = LocalSelfAttention(c, k)
    x = torch.randn(1, c, 4, 5)
    q = F.conv2d(x, sa.query.weight)[0]
    keys = F.conv2d(F.pad(x, [1] * 4), sa.key.weight)[0]
    values = F.conv2d(F.pad(x, [1] * 4), sa.value.weight)[0]
    out = torch.zeros(c, 4, 5)
    for ch in range(c):
        for i in range(4):
            for j in range(5):
                logits, vals = [], []
                for di in range(k):
                    for dj in range(k):
                        rel = sa.rel_rows[ch, di] if ch < c // 2 else sa.rel_cols[ch - c // 2, dj]
                        logits.append(q[ch, i, j] * (keys[ch, i + di, j + dj] + rel))
                        vals.append(values[ch, i + di, j + dj])
                weights = torch.softmax(torch.stack(logits), 0)
                out[ch, i, j] = (weights * torch.stack(vals)).sum()
    torch.testing.assert_close(sa(x)[0], out)


def test_cost_volume_against_loop():
    torch.manual_seed(0)
    c, h, w, radius = 5, 3, 4, 2
    f_e, f_d = torch.randn(1, c, h, w), torch.randn(1, c, h, w)
    cost = cost_volume(f_e, f_d, radius)
    k = 2 * radius + 1
    assert cost.shape == (1, k * k, h, w)
    for dy in range(k):
        for dx in range(k):
            for y in range(h):
                for x in range(w):
                    yy, xx = y + dy - radius, x + dx - radius
                    inside = 0 <= yy < h and 0 <= xx < w
                    want = (f_e[0, :, y, x] @ f_d[0, :, yy, xx]) / math.sqrt(c) if inside else 0.0
                    torch.testing.assert_close(cost[0, dy * k + dx, y, x], torch.as_tensor(want))


def test_deformable_align_starts_as_plain_conv():
    torch.manual_seed(0)
    align = DeformableAlign(8, radius=1)
    f_d, f_e = torch.randn(2, 8, 4, 5), torch.randn(2, 8, 4, 5)
    expected = F.conv2d(f_d, align.weight, align.bias, padding=1)  # zero-initialised offsets
    torch.testing.assert_close(align(f_d, f_e), expected, atol=1e-5, rtol=1e-5)
    with torch.no_grad():
        align.offsets.bias[:18] = 0.5  # every tap moved by half a pixel
    assert not torch.allclose(align(f_d, f_e), expected, atol=1e-3)


def test_conv_gru_skips_its_orthogonal_init_only_while_weights_are_loaded():
    from steerfuse.models.initialisation import initialising, weights_from_checkpoint

    torch.manual_seed(0)
    with weights_from_checkpoint():
        assert not initialising()
        loaded = ConvGRU(8)
    assert initialising()
    w = loaded.update.weight.reshape(8, -1)
    assert not torch.allclose(w @ w.T, torch.eye(8), atol=1e-3)  # PyTorch's default init
    fresh = ConvGRU(8)
    w = fresh.update.weight.reshape(8, -1)
    torch.testing.assert_close(w @ w.T, torch.eye(8), atol=1e-5, rtol=0)
    loaded.load_state_dict(fresh.state_dict())
    x, h = torch.randn(1, 8, 2, 2), torch.randn(1, 8, 2, 2)
    torch.testing.assert_close(loaded(x, h), fresh(x, h))


def test_the_lightning_module_runs_its_network_with_centre_taps_the_bare_network_dense():
    # validation, evaluate and robustness go through SteeringModule; export and the FLOP
    # count run the bare network, so only the module enters centre_tap_inference()
    from steerfuse.config import ModelParams, TrainParams
    from steerfuse.models.fusion.centre_tap import centre_tap_active
    from steerfuse.preprocess.normalise import NormStats
    from steerfuse.training.module import SteeringModule

    stats = NormStats(0.5, 0.25, (1.0, 2.0, 0.5), (0.5, 1.0, 0.25), (0, 1))
    module = SteeringModule.create("lidar", ModelParams(), TrainParams(), stats).eval()
    seen = []
    network_forward = module.network.forward

    def recording(depth, events):
        seen.append(centre_tap_active())
        return network_forward(depth, events)

    module.network.forward = recording
    depth, events = torch.randn(2, 2, 65, 87), torch.randn(2, 3, 65, 87)
    batch = {"depth": depth, "events": events, "steering": torch.zeros(2)}
    with torch.no_grad():
        module(depth, events)
        module.validation_step(batch, 0)
        module.network(depth, events)
    assert seen == [True, True, False]


def test_safusion_keeps_the_scale_of_pooled_features_at_init():
    # On 1x1 maps its 3x3 convs see data with the centre tap only; PyTorch's default init
    # (sized for 9 taps) shrank f_S ~65x below the encoders' features and the row never
    # learned. The gates (two sigmoids ~0.5) leave f_S within a few x of its inputs.
    torch.manual_seed(0)
    f_d, f_e = torch.randn(64, 128, 1, 1), torch.randn(64, 128, 1, 1)
    with torch.no_grad():
        ratio = float(build_block("safusion", 128)(f_d, f_e).std())
    assert 0.1 < ratio < 3.0


def test_safusion_trains_on_pooled_maps_from_centre_taps_with_the_dense_gradients():
    # training and (inside centre_tap_inference) evaluation take the centre taps of its
    # 5x5 and 3x3 convs on 1x1 maps: the same outputs and gradients as the dense block that
    # export runs, without mkldnn's slow k x k backward (10.1 s of a SAFusion CPU step)
    torch.manual_seed(0)
    block = build_block("safusion", 32)
    # non-zero offsets, so the deformable sampling is exercised as well
    torch.nn.init.normal_(block.align.offsets.weight, std=0.3)
    f_d, f_e = torch.randn(4, 32, 1, 1), torch.randn(4, 32, 1, 1)
    dense_calls = []
    convs = [block.align.offset_features[0], block.align.offsets, block.spatial]
    convs += [block.head[0], block.head[2]]
    for conv in convs:
        conv.forward = (lambda f: lambda x: dense_calls.append(1) or f(x))(conv.forward)

    def outputs_and_grads(train: bool):
        block.train(train)
        block.zero_grad()
        out = block(f_d, f_e)
        out.square().sum().backward()
        return out.detach(), [p.grad.clone() for p in block.parameters()]

    fast, fast_grads = outputs_and_grads(True)
    assert dense_calls == []
    dense, dense_grads = outputs_and_grads(False)  # eval outside the context: dense
    assert len(dense_calls) == len(convs)
    torch.testing.assert_close(fast, dense, atol=1e-5, rtol=1e-4)
    for got, want in zip(fast_grads, dense_grads, strict=True):
        torch.testing.assert_close(got, want, atol=1e-5, rtol=1e-4)
    block.eval()
    with torch.no_grad(), centre_tap_inference():
        torch.testing.assert_close(block(f_d, f_e), dense, atol=1e-5, rtol=1e-4)
    assert len(dense_calls) == len(convs)


def test_renet_rms_normalisation_against_a_loop():
    from steerfuse.models.fusion.renet import rms_normalised

    x = torch.randn(3, 5, 2, 2, dtype=torch.float64)
    x[0, :, 0, 0] = 0.0  # an all-zero pixel (after a ReLU) stays zero
    ref = torch.zeros_like(x)
    for b in range(3):
        for i in range(2):
            for j in range(2):
                v = x[b, :, i, j]
                rms = math.sqrt(sum(float(c) ** 2 for c in v) / 5)
                ref[b, :, i, j] = v / rms if rms > 0 else v
    torch.testing.assert_close(rms_normalised(x), ref)


@pytest.mark.parametrize("normalised", [True, False])
def test_renet_products_scale_with_the_features(normalised):
    """Eval mode, features 100x larger: the normalised block's output grows about linearly
    (degree one), the paper's raw products at least quadratically (the unstable original)."""
    torch.manual_seed(0)
    block = build_block("renet", SMALL, normalised_products=normalised).eval()
    assert count_parameters(block) == count_parameters(build_block("renet", SMALL))
    f_d, f_e = torch.randn(4, SMALL, 1, 1), torch.randn(4, SMALL, 1, 1)
    with torch.no_grad(), centre_tap_inference():
        small = block(f_d, f_e).norm()
        large = block(100 * f_d, 100 * f_e).norm()
    growth = float(large / small)
    if normalised:
        assert growth < 2 * 100
    else:
        assert growth > 100**2
