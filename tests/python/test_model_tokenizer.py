"""Tokenizer (VQ-VAE) and quantizer: shapes, unknown handling, nearest code, straight-through."""
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "python"))

from occwm.model import PRESETS, OccTokenizer, VectorQuantizer, get_config  # noqa: E402
from occwm.model.losses import tokenizer_loss  # noqa: E402
from occwm.model.quantizer import perplexity  # noqa: E402

torch.set_num_threads(1)


def random_labels(batch=1, grid=(60, 60, 36), unknown=0.6, seed=0):
    g = torch.Generator().manual_seed(seed)
    labels = torch.randint(0, 12, (batch, *grid), generator=g).to(torch.uint8)
    labels[torch.rand(labels.shape, generator=g) < unknown] = 255
    return labels


@pytest.mark.parametrize("preset", list(PRESETS))
def test_forward_backward_shapes_finite(preset):
    torch.manual_seed(0)
    tok = OccTokenizer(get_config(preset).tokenizer).train()
    labels = random_labels()
    out = tok(labels)
    assert out.logits.shape == (1, 12, 60, 60, 36)
    assert out.quant.indices.shape == (1, 30, 30) and out.quant.indices.dtype == torch.int64
    assert out.quant.z_q.shape == (1, 64, 30, 30)
    losses = tokenizer_loss(out, labels)
    losses["loss"].backward()
    for k, v in losses.items():
        assert torch.isfinite(v), k
    for name, p in tok.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all(), name
    assert tok.encoder.conv_in.weight.grad.abs().sum() > 0  # reached through the quantizer


def test_unknown_is_13th_embedding_and_invalid_labels_rejected():
    tok = OccTokenizer(get_config("small").tokenizer)
    labels = torch.tensor([[0, 5, 11, 255]], dtype=torch.uint8)
    assert tok.class_embed.input_indices(labels).tolist() == [[0, 5, 11, 12]]
    assert tok.class_embed.embedding.num_embeddings == 13
    with pytest.raises(ValueError):
        tok.class_embed.input_indices(torch.tensor([12], dtype=torch.uint8))


def test_height_folds_into_channels_z_major():
    cfg = get_config("small").tokenizer
    tok = OccTokenizer(cfg)
    labels = random_labels(grid=(4, 3, 5), seed=3)
    bev = tok.class_embed(labels)
    d = cfg.class_embed_dim
    assert bev.shape == (1, 5 * d, 4, 3)
    emb = tok.class_embed.embedding.weight
    x, y, z = 2, 1, 3
    idx = tok.class_embed.input_indices(labels)[0, x, y, z]
    torch.testing.assert_close(bev[0, z * d:(z + 1) * d, x, y], emb[idx])


def test_nearest_code_matches_brute_force():
    torch.manual_seed(0)
    vq = VectorQuantizer(512, 64)
    with torch.no_grad():
        vq.embedding.weight.normal_()
    z = torch.randn(300, 64)
    brute = torch.cdist(z.double(), vq.embedding.weight.double()).argmin(dim=1)
    assert torch.equal(vq.nearest(z), brute)
    # An exact code vector maps to itself.
    assert vq.nearest(vq.embedding.weight[[7, 300]].detach()).tolist() == [7, 300]


def test_straight_through_and_loss_routing():
    torch.manual_seed(0)
    vq = VectorQuantizer(16, 4)
    with torch.no_grad():
        vq.embedding.weight.normal_()
    z_e = torch.randn(2, 4, 3, 3, requires_grad=True)
    out = vq(z_e)
    # Forward value is the chosen code ...
    torch.testing.assert_close(out.z_q, vq.lookup(out.indices))
    # ... and the gradient passes to z_e unchanged (straight-through).
    w = torch.randn_like(out.z_q)
    (out.z_q * w).sum().backward()
    torch.testing.assert_close(z_e.grad, w)
    assert vq.embedding.weight.grad is None
    # The codebook loss trains only the codes, the commitment loss only the encoder side.
    z_e.grad = None
    out = vq(z_e)
    out.codebook_loss.backward(retain_graph=True)
    assert z_e.grad is None and vq.embedding.weight.grad.abs().sum() > 0
    vq.embedding.weight.grad = None
    out.commitment_loss.backward()
    assert vq.embedding.weight.grad is None and z_e.grad.abs().sum() > 0
    torch.testing.assert_close(out.loss, out.codebook_loss + 0.25 * out.commitment_loss)


def test_usage_statistics_and_dead_code_restart():
    assert float(perplexity(torch.ones(512))) == pytest.approx(512, rel=1e-5)
    assert float(perplexity(torch.tensor([0.0, 9.0, 0.0]))) == pytest.approx(1.0)
    torch.manual_seed(0)
    vq = VectorQuantizer(8, 2, dead_code_threshold=0.5).train()
    with torch.no_grad():
        vq.embedding.weight.copy_(torch.arange(16.0).view(8, 2))
    z_e = torch.zeros(1, 2, 4, 4)  # every vector nearest to code 0
    for _ in range(200):
        out = vq(z_e)
    assert out.codes_used == 1 and float(out.perplexity) == pytest.approx(1.0)
    assert vq.dead_codes() == 7
    z_e2 = torch.randn(1, 2, 4, 4) + 100.0
    assert vq.restart_dead_codes(z_e2, generator=torch.Generator().manual_seed(0)) == 7
    assert vq.dead_codes() == 0
    moved = vq.embedding.weight[1:]
    assert (moved > 90).all()  # restarted onto encoder outputs
    torch.testing.assert_close(vq.embedding.weight[0], torch.tensor([0.0, 1.0]))  # live code kept
    assert "usage" not in vq.state_dict()  # training statistic, not exported


def test_tokenize_and_decode_tokens_agree_with_forward():
    torch.manual_seed(0)
    tok = OccTokenizer(get_config("small").tokenizer).eval()
    labels = random_labels(batch=2, seed=1)
    with torch.no_grad():
        out = tok(labels)
        tokens = tok.tokenize(labels)
        assert torch.equal(tokens, out.quant.indices)
        torch.testing.assert_close(tok.decode_tokens(tokens), out.logits)
