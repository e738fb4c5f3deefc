"""World model: shapes, causality, pose conditioning, streaming == full recompute, no NaNs."""
import dataclasses
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "python"))

from occwm.model import PRESETS, VARIANTS, RoboOccWorld, get_config  # noqa: E402
from occwm.model.ccsa import CCSA, CausalStateAttention  # noqa: E402
from occwm.model.hsta import CausalConv3d  # noqa: E402
from occwm.model.losses import token_ce  # noqa: E402

torch.set_num_threads(1)

CASES = [(p, v) for p in PRESETS for v in VARIANTS]
HW = (5, 6)  # tiny and non-square, so an X/Y mix-up cannot pass


def build(preset, variant, dtype=torch.float64, seed=0, **overrides):
    torch.manual_seed(seed)
    cfg = dataclasses.replace(get_config(preset, variant).world_model, **overrides)
    return RoboOccWorld(cfg).to(dtype)


@torch.no_grad()
def perturb(model, seed=1):
    """Give the zero-initialised modulation and the BatchNorm statistics non-trivial values,
    so that attention, pose and normalisation all take part in what the tests check."""
    g = torch.Generator().manual_seed(seed)
    for m in model.modules():
        if isinstance(m, CCSA):
            m.modulation.weight.copy_(0.3 * torch.randn(m.modulation.weight.shape, generator=g))
            m.modulation.bias.copy_(0.3 * torch.randn(m.modulation.bias.shape, generator=g))
        elif isinstance(m, torch.nn.BatchNorm3d):
            m.running_mean.copy_(0.2 * torch.randn(m.running_mean.shape, generator=g))
            m.running_var.copy_(torch.rand(m.running_var.shape, generator=g) + 0.5)
            m.weight.copy_(1 + 0.2 * torch.randn(m.weight.shape, generator=g))
            m.bias.copy_(0.2 * torch.randn(m.bias.shape, generator=g))
    return model.eval()


def inputs(model, batch=2, frames=5, seed=2, dtype=torch.float64):
    g = torch.Generator().manual_seed(seed)
    cfg = model.cfg
    tokens = torch.randint(0, cfg.codebook_size, (batch, frames, *HW), generator=g)
    poses = torch.randn(batch, frames, cfg.pose_dim, generator=g, dtype=dtype)
    return tokens, poses


@pytest.mark.parametrize("preset,variant", CASES)
def test_shapes(preset, variant):
    model = build(preset, variant, torch.float32).eval()
    tokens, poses = inputs(model, dtype=torch.float32)
    with torch.no_grad():
        out = model.forward_full(tokens, poses)
    assert out.shape == (2, model.cfg.codebook_size, 5, *HW)


@pytest.mark.parametrize("preset,variant", CASES)
def test_causality(preset, variant):
    model = perturb(build(preset, variant))
    tokens, poses = inputs(model, frames=6)
    t = 2
    tokens2, poses2 = tokens.clone(), poses.clone()
    tokens2[:, t + 1:] = torch.randint(0, model.cfg.codebook_size, tokens2[:, t + 1:].shape)
    poses2[:, t + 1:] = torch.randn(poses2[:, t + 1:].shape, dtype=poses.dtype)
    with torch.no_grad():
        a = model.forward_full(tokens, poses)
        b = model.forward_full(tokens2, poses2)
    torch.testing.assert_close(a[:, :, :t + 1], b[:, :, :t + 1], rtol=0, atol=1e-12)
    assert (a[:, :, t + 1:] - b[:, :, t + 1:]).abs().max() > 1e-3  # the change did propagate


@pytest.mark.parametrize("preset,variant", CASES)
@pytest.mark.parametrize("window", [None, 3])
def test_streaming_equals_full(preset, variant, window):
    overrides = {} if window is None else {"attn_window": window}
    model = perturb(build(preset, variant, **overrides))
    frames = 7  # > window 3: exercises K/V eviction
    tokens, poses = inputs(model, frames=frames)
    with torch.no_grad():
        full = model.forward_full(tokens, poses)
        state = model.init_state(2, HW)
        steps = [model.step(state, tokens[:, t], poses[:, t]) for t in range(frames)]
    assert state.frame == frames
    torch.testing.assert_close(torch.stack(steps, dim=2), full, rtol=0, atol=1e-9)


@pytest.mark.parametrize("preset", list(PRESETS))
@pytest.mark.parametrize("variant", ["roboocc", "ccsa-only"])
def test_pose_conditioning(preset, variant):
    model = build(preset, variant).eval()
    tokens, poses = inputs(model)
    poses2 = poses.clone()
    t = 2
    poses2[:, t] += 1.0
    with torch.no_grad():
        # adaLN-Zero: at initialisation the pose has no effect at all.
        torch.testing.assert_close(model(tokens, poses), model(tokens, poses2), rtol=0, atol=0)
        perturb(model)
        a, b = model(tokens, poses), model(tokens, poses2)
    torch.testing.assert_close(a[:, :, :t], b[:, :, :t], rtol=0, atol=1e-12)  # causal in the pose too
    assert (a[:, :, t] - b[:, :, t]).abs().max() > 1e-3


@pytest.mark.parametrize("variant", ["occworld", "hsta-only"])
def test_pose_free_variants_ignore_pose(variant):
    model = perturb(build("small", variant))
    tokens, poses = inputs(model)
    with torch.no_grad():
        torch.testing.assert_close(model(tokens, None), model(tokens, poses), rtol=0, atol=0)
    assert not any("pose" in n or "modulation" in n for n, _ in model.named_parameters())


def test_pose_required_when_conditioned():
    model = build("small", "roboocc")
    tokens, _ = inputs(model)
    with pytest.raises(ValueError):
        model(tokens, None)


@pytest.mark.parametrize("preset,variant", CASES)
def test_forward_backward_finite(preset, variant):
    model = build(preset, variant, torch.float32).train()
    tokens, poses = inputs(model, frames=5, dtype=torch.float32)
    logits = model(tokens[:, :-1], poses[:, :-1])
    loss = token_ce(logits, tokens[:, 1:])
    loss.backward()
    assert torch.isfinite(loss)
    for name, p in model.named_parameters():
        assert p.grad is not None, name
        assert torch.isfinite(p.grad).all(), name
    if model.cfg.uses_ccsa:
        # The zero-initialised modulation still receives a gradient, so pose conditioning can learn.
        assert model.encoder.layers[0].ccsa.modulation.weight.grad.abs().sum() > 0


def test_parameter_names_and_shapes():
    model = RoboOccWorld(get_config("paper").world_model)
    shapes = {n: tuple(t.shape) for n, t in model.state_dict().items()}
    c = 64
    expected = {
        "input_embed.codebook": (512, 64),
        "input_embed.proj.weight": (c, 64),
        "encoder.layers.0.hsta.long.norm.weight": (c,),
        "encoder.layers.0.hsta.long.conv1.weight": (c, c, 7, 1, 1),
        "encoder.layers.0.hsta.long.conv2.weight": (c, c, 7, 1, 1),
        "encoder.layers.0.hsta.short.conv1.weight": (c, c, 3, 7, 7),
        "encoder.layers.0.hsta.short.conv2.weight": (c, c, 3, 3, 3),
        "encoder.layers.0.hsta.fuse.weight": (c, 2 * c, 1, 1, 1),
        "encoder.layers.0.ccsa.pose_mlp.fc1.weight": (64, 18),
        "encoder.layers.0.ccsa.pose_mlp.fc2.weight": (64, 64),
        "encoder.layers.0.ccsa.modulation.weight": (6 * c, 64),
        "encoder.layers.0.ccsa.attn.q_proj.weight": (c, c),
        "encoder.layers.0.ccsa.attn.alibi_slopes": (4,),
        "encoder.layers.5.ccsa.ffn.fc1.weight": (256, c),
        "middle.blocks.1.conv2.weight": (c, c, 3, 3),
        "decoder.layers.5.hsta.short.conv1.weight": (c, c, 3, 7, 7),
        "decoder.layers.0.ccsa.attn.v_proj.weight": (c, c),
        "head.proj.weight": (512, c),
    }
    for name, shape in expected.items():
        assert shapes.get(name) == shape, name
    assert not any(n.startswith("encoder.layers.6") or n.startswith("middle.blocks.2") for n in shapes)
    occ = RoboOccWorld(get_config("paper", "occworld").world_model).state_dict()
    assert occ["encoder.layers.0.spatial.short.conv1.weight"].shape == (c, c, 1, 7, 7)
    assert "encoder.layers.0.temporal_attn.norm1.weight" in occ


def test_stream_state_layout():
    model = RoboOccWorld(get_config("small").world_model).eval()
    state = model.init_state(1, HW)
    convs = {n for n, m in model.named_modules() if isinstance(m, CausalConv3d) and m.time_pad > 0}
    attns = {n for n, m in model.named_modules() if isinstance(m, CausalStateAttention)}
    assert set(state.cache) == convs | attns
    c = model.cfg.dim
    assert state.cache["encoder.layers.0.hsta.long.conv1"].shape == (1, c, 6, *HW)
    assert state.cache["encoder.layers.0.hsta.short.conv1"].shape == (1, c, 2, *HW)
    k, v = state.cache["decoder.layers.0.ccsa.attn"]
    assert k.shape == (HW[0] * HW[1], model.cfg.num_heads, 0, c // model.cfg.num_heads)
    with pytest.raises(RuntimeError):
        model.train().step(state, torch.zeros(1, *HW, dtype=torch.long), torch.zeros(1, 18))


def test_temporal_bias_is_shift_invariant_and_optional():
    attn = CausalStateAttention(8, 2, window=3)
    bias = attn.score_bias(5)
    assert torch.isinf(bias[:, 0, 1]).all() and torch.isinf(bias[:, 4, 0]).all()  # future, outside window
    torch.testing.assert_close(bias[:, 2, 1], bias[:, 4, 3])  # depends on distance only
    assert (bias[:, 2, 2] == 0).all()
    flat = CausalStateAttention(8, 2, window=3, temporal_bias="none").score_bias(5)
    assert (flat[torch.isfinite(flat)] == 0).all()
