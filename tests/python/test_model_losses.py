"""Losses: Lovasz-softmax against brute force, ignore of unknown, CE."""
import itertools
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "python"))

from occwm.model.losses import lovasz_softmax, lovasz_softmax_flat, occupancy_ce  # noqa: E402

torch.set_num_threads(1)


def jaccard_loss(errors: set, fg: set) -> float:
    """Delta_J(S) = 1 - |fg minus S| / |fg union S|, the set function being extended."""
    union = fg | errors
    return 1.0 - len(fg - errors) / len(union) if union else 0.0


def lovasz_by_thresholds(m, fg):
    """Lovasz extension as the integral over theta of Delta({i : m_i >= theta})."""
    levels = sorted(set(m.tolist()) | {0.0}, reverse=True)
    total = 0.0
    for hi, lo in zip(levels, levels[1:]):
        total += (hi - lo) * jaccard_loss({i for i, v in enumerate(m.tolist()) if v >= hi}, fg)
    return total


def lovasz_by_permutations(m, fg):
    """Delta_J is submodular, so its extension is the max over all greedy vertices (all orders)."""
    n = len(m)
    best = -1.0
    for perm in itertools.permutations(range(n)):
        val, prev, s = 0.0, 0.0, set()
        for i in perm:
            s.add(i)
            cur = jaccard_loss(s, fg)
            val += float(m[i]) * (cur - prev)
            prev = cur
        best = max(best, val)
    return best


@pytest.mark.parametrize("seed", range(4))
def test_lovasz_matches_brute_force(seed):
    g = torch.Generator().manual_seed(seed)
    n, k = 6, 3
    probs = torch.softmax(torch.randn(n, k, generator=g, dtype=torch.float64), dim=1)
    labels = torch.randint(0, k, (n,), generator=g)
    per_class = []
    for c in range(k):
        fg = {i for i in range(n) if labels[i] == c}
        if not fg:
            continue  # "present" classes only
        m = ((labels == c).double() - probs[:, c]).abs()
        a, b = lovasz_by_thresholds(m, fg), lovasz_by_permutations(m, fg)
        assert a == pytest.approx(b, abs=1e-12)
        per_class.append(a)
    assert float(lovasz_softmax_flat(probs, labels)) == pytest.approx(sum(per_class) / len(per_class), abs=1e-12)


def test_lovasz_binary_case():
    # Two classes; class 1 present: explicit check of the foreground extension on 5 voxels.
    p1 = torch.tensor([0.9, 0.2, 0.6, 0.4, 0.1], dtype=torch.float64)
    probs = torch.stack([1 - p1, p1], dim=1)
    labels = torch.tensor([1, 1, 0, 0, 0])
    expected = []
    for c in (0, 1):
        fg = {i for i in range(5) if labels[i] == c}
        expected.append(lovasz_by_permutations(((labels == c).double() - probs[:, c]).abs(), fg))
    assert float(lovasz_softmax_flat(probs, labels)) == pytest.approx(sum(expected) / 2, abs=1e-12)


def test_lovasz_hard_prediction_is_one_minus_iou():
    g = torch.Generator().manual_seed(0)
    k = 12
    labels = torch.randint(0, k, (2, 7, 6, 5), generator=g)
    labels[labels == 9] = 3  # make one class absent from the ground truth
    pred = torch.where(torch.rand(labels.shape, generator=g) < 0.7, labels,
                       torch.randint(0, k, labels.shape, generator=g))
    logits = 50.0 * torch.nn.functional.one_hot(pred, k).movedim(-1, 1).double()
    ious = []
    for c in range(k):
        gt, pr = labels == c, pred == c
        if gt.any():
            ious.append((gt & pr).sum().item() / (gt | pr).sum().item())
    expected = 1.0 - sum(ious) / len(ious)
    assert float(lovasz_softmax(logits, labels)) == pytest.approx(expected, abs=1e-9)


def test_unknown_voxels_are_ignored():
    g = torch.Generator().manual_seed(1)
    logits = torch.randn(1, 12, 4, 4, 3, generator=g, requires_grad=True)
    labels = torch.randint(0, 12, (1, 4, 4, 3), generator=g).to(torch.uint8)
    labels[0, :2] = 255
    known = labels != 255
    flat_logits = logits.movedim(1, -1)[known]  # (N, 12)
    flat_labels = labels[known].long()
    ce = occupancy_ce(logits, labels)
    torch.testing.assert_close(ce, torch.nn.functional.cross_entropy(flat_logits, flat_labels))
    lov = lovasz_softmax(logits, labels)
    torch.testing.assert_close(lov, lovasz_softmax_flat(torch.softmax(flat_logits, 1), flat_labels))
    (ce + lov).backward()
    assert (logits.grad[0, :, :2] == 0).all()  # no gradient from unknown voxels
    assert torch.isfinite(logits.grad).all()
    all_unknown = torch.full((1, 4, 4, 3), 255, dtype=torch.uint8)
    assert float(lovasz_softmax(logits, all_unknown)) == 0.0
