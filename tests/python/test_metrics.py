"""occwm.metrics: the protocol rules, and exact agreement with `occwm eval --pred --data`."""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import make_sequence, structured_labels
from occwm import metrics as M
from occwm import sequence as S
from occwm.classes import SEMANTIC_NAMES


def conf(gt, pred, mask=None):
    return M.Confusion().add(np.array(gt, np.uint8), np.array(pred, np.uint8), mask)


def test_hand_computed_scores():
    # gt:   empty empty floor floor wall  chair
    # pred: empty floor floor empty wall  wall
    s = M.score(conf([0, 0, 2, 2, 3, 5], [0, 2, 2, 0, 3, 3]))
    # geometric: tp = floor/floor, wall/wall, chair/wall = 3; fp = empty->floor = 1; fn = 1
    assert s.iou == 3 / 5
    assert s.per_class[1] == 1 / 3  # floor: tp 1, fp 1, fn 1
    assert s.per_class[2] == 1 / 2  # wall: tp 1, fp 1 (chair), fn 0
    assert s.per_class[4] == 0.0  # chair: fn 1
    assert s.present == [False, True, True, False, True] + [False] * 6
    assert s.miou == (1 / 3 + 1 / 2 + 0.0) / 3
    assert s.voxels == 6


def test_unknown_gt_excluded_and_unknown_prediction_is_empty():
    c = conf([255, 255, 0, 2], [2, 0, 255, 255])
    assert c.total() == 2
    assert c.counts[0, 0] == 1 and c.counts[2, 0] == 1
    s = M.score(c)
    assert s.iou == 0.0 and s.per_class[1] == 0.0


def test_absent_classes_are_nan_and_left_out_of_miou():
    s = M.score(conf([0, 2, 2], [0, 2, 2]))
    assert s.per_class[1] == 1.0
    absent = [i for i, p in enumerate(s.present) if not p]
    assert len(absent) == 10 and all(math.isnan(s.per_class[i]) for i in absent)
    assert s.miou == 1.0  # the mean over the one present class, not 11 classes with 1.0
    d = s.as_dict()
    assert d["units"] == "percent" and d["miou"] == 100.0
    assert d["per_class_iou"]["floor"] == 100.0 and d["per_class_iou"]["tvs"] is None
    assert list(d["per_class_iou"]) == list(SEMANTIC_NAMES)


def test_nothing_occupied_or_nothing_counted():
    s = M.score(conf([0, 0, 255], [0, 255, 7]))
    assert math.isnan(s.iou) and math.isnan(s.miou) and not any(s.present)
    assert s.as_dict()["iou"] is None and s.as_dict()["miou"] is None
    s = M.score(M.Confusion())
    assert s.voxels == 0 and math.isnan(s.iou)


def test_mask_selects_voxels():
    gt = np.array([2, 2, 3, 3], np.uint8)
    pred = np.array([2, 0, 3, 0], np.uint8)
    s = M.score(M.Confusion().add(gt, pred, np.array([1, 0, 1, 0])))
    assert s.iou == 1.0 and s.voxels == 2
    s = M.score(M.Confusion().add(gt, pred, np.array([True, True, False, False])))
    assert s.iou == 0.5


def test_accumulated_over_the_set_not_averaged_per_frame():
    a_gt, a_pr = [2] * 9 + [0], [2] * 9 + [0]  # frame IoU 1.0, 9 voxels
    b_gt, b_pr = [2, 0], [0, 2]  # frame IoU 0.0
    c = conf(a_gt, a_pr).merge(conf(b_gt, b_pr))
    assert M.score(c).iou == 9 / 11
    c2 = M.Confusion().add(np.array(a_gt, np.uint8), np.array(a_pr, np.uint8))
    c2.add(np.array(b_gt, np.uint8), np.array(b_pr, np.uint8))
    assert c2 == c


def test_invalid_input_raises():
    with pytest.raises(ValueError, match="label 12 at voxel 1"):
        conf([0, 12], [0, 0])
    with pytest.raises(ValueError, match="label 200 at voxel 0"):
        conf([0, 0], [200, 0])
    with pytest.raises(ValueError, match="label 13 at voxel 0"):
        conf([13], [13])  # the GT label is reported when both are bad
    with pytest.raises(ValueError, match="prediction 3"):
        conf([0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="mask has 1"):
        conf([0, 0], [0, 0], np.array([1]))
    # Invalid labels are refused even where GT is unknown or masked out, as in C++.
    with pytest.raises(ValueError):
        conf([255], [99])


def test_bincount_matches_a_plain_loop():
    rng = np.random.default_rng(3)
    gt = structured_labels(rng, (20, 20, 10))
    pred = structured_labels(rng, (20, 20, 10))
    mask = rng.random(gt.shape) < 0.5
    c = M.Confusion().add(gt, pred, mask)
    ref = np.zeros((12, 12), np.uint64)
    for g, p, m in zip(gt.ravel(), pred.ravel(), mask.ravel()):
        if g == 255 or not m:
            continue
        ref[g, 0 if p == 255 else p] += 1
    assert np.array_equal(c.counts, ref)


# ------------------------------------------------------------------------------------------
# Exact agreement with the C++ metrics through `occwm eval --pred P --data D --json`


def _py_scores(gt_seqs, pred_seqs, region):
    c = M.Confusion()
    for g, p in zip(gt_seqs, pred_seqs):
        by_index = {f.index: f for f in g.frames}
        for pf in p.frames:
            gf = by_index[pf.index]
            c.add(gf.labels, pf.labels, gf.in_view if region == "view" else None)
    return M.score(c)


def _assert_same(cpp: dict, py: M.Scores, region: str):
    d = py.as_dict(percent=True)
    assert cpp["units"] == "percent"
    assert cpp["region"] == region
    assert cpp["voxels"] == py.voxels  # exact counts
    for key in ("iou", "miou"):
        assert (cpp[key] is None) == (d[key] is None), key
        if d[key] is not None:
            assert abs(cpp[key] - d[key]) <= 1e-9, (key, cpp[key], d[key])
    assert set(cpp["per_class_iou"]) == set(SEMANTIC_NAMES)
    for name in SEMANTIC_NAMES:
        a, b = cpp["per_class_iou"][name], d["per_class_iou"][name]
        assert (a is None) == (b is None), name
        if b is not None:
            assert abs(a - b) <= 1e-9, (name, a, b)


@pytest.mark.parametrize("region", ["whole", "view"])
def test_python_and_cpp_metrics_agree_exactly(tmp_path, run_occwm_json, region):
    gt_dir, pred_dir = tmp_path / "gt", tmp_path / "pred"
    gt_dir.mkdir()
    pred_dir.mkdir()
    gts, preds = [], []
    rng = np.random.default_rng(21)
    for s in range(2):
        # GT: no tvs anywhere, no window in scene 1; masks on every frame (for region view).
        classes = (1, 2, 3, 4, 5, 6, 7, 8, 10, 11) if s == 0 else (1, 2, 3, 5, 8, 10)
        g = make_sequence(seed=100 + s, frames=4, classes=classes, in_view="all",
                          scene_id=f"scene{s:04d}_00")
        # Prediction: a noisy copy of GT frames 1..3 (not 0) with some 255 and some new labels;
        # never predicts tvs either, so tvs is absent from the whole evaluation.
        p = make_sequence(seed=200 + s, frames=4, classes=classes, in_view="none",
                          scene_id=g.scene_id)
        p.frames = p.frames[1:]
        for pf in p.frames:
            gl = g.frames[pf.index].labels
            keep = rng.random(gl.shape) < 0.7
            lab = np.where(keep, gl, pf.labels).astype(np.uint8)
            lab[rng.random(gl.shape) < 0.02] = 255
            pf.labels = lab
        S.write_sequence(gt_dir / f"{g.scene_id}.occseq", g)
        S.write_sequence(pred_dir / f"{p.scene_id}.occseq", p)
        gts.append(g)
        preds.append(p)
    py = _py_scores(gts, preds, region)
    assert not py.present[SEMANTIC_NAMES.index("tvs")]  # the fixture has an absent class
    cpp = run_occwm_json("eval", "--pred", pred_dir, "--data", gt_dir, "--region", region, "--json")
    assert cpp["frames_evaluated"] == 6
    assert cpp["per_class_iou"]["tvs"] is None
    _assert_same(cpp, py, region)
