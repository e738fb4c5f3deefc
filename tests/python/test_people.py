"""The people track in Python (13-class tables: person = 12): the metrics' class count from the
data's class table, region dynamic, the motion baseline and history-vote over 13 classes in
occwm.protocol, scored exactly as `occwm eval --baseline ... --region ... --json` scores them."""
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import assert_same_eval

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "python"))

from occwm import evaluate, metrics, protocol  # noqa: E402
from occwm.classes import PERSON, class_entry, class_names  # noqa: E402
from occwm.train.data import read_scene, split_files  # noqa: E402


@pytest.fixture(scope="module")
def people(tmp_path_factory, run_occwm):
    """The val scenes of tiny-view-people (observed labels: a depth camera's view) and of
    tiny-people (the ground truth observed), 17 frames; one/ holds a single view scene."""
    d = tmp_path_factory.mktemp("people")
    for track in ("tiny-view-people", "tiny-people"):
        run_occwm("synth", "--track", track, "--seed", "1", "--frames", "17", "--only", "val",
                  "--threads", "1", "--quiet", "--out", d / track, timeout=300)
    (d / "one").mkdir()
    first = sorted((d / "tiny-view-people" / "val").glob("*.occseq"))[0]
    (d / "one" / first.name).symlink_to(first)
    return d


def scenes_of(data: Path):
    scenes = [read_scene(p) for p in split_files(data, "val")]
    for s in scenes:
        assert s.classes == 13 and (s.labels == PERSON).any()
    return scenes


# ---------------------------------------------------------------------------------------------
# Metrics and names


def test_class_count_of_the_metrics():
    gt = np.array([0, 12, 12, 3, 255], np.uint8)
    pred = np.array([12, 12, 0, 3, 12], np.uint8)
    with pytest.raises(ValueError, match=r"label 12 at voxel 0 is not a class \(0..11\)"):
        metrics.Confusion().add(gt, pred)
    c = metrics.Confusion(13).add(gt, pred)
    assert c.classes == 13 and c.counts.shape == (13, 13) and c.total() == 4
    s = metrics.score(c)
    assert s.classes == 13 and len(s.per_class) == 12 and s.names[-1] == "person"
    assert s.per_class[11] == pytest.approx(1 / 3)  # person: TP 1, FP 1, FN 1
    assert s.iou == pytest.approx(2 / 4)  # occupied = any class 1..12
    assert s.as_dict()["per_class_iou"]["person"] == pytest.approx(100 / 3)
    assert list(s.as_dict()["per_class_iou"]) == list(class_names(13))
    # merge: an empty confusion takes the other's class count; counts of different counts refuse
    pooled = metrics.Confusion().merge(metrics.Confusion(13)).merge(c)
    assert pooled == c
    with pytest.raises(ValueError, match="merging counts of 12 classes into counts of 13"):
        pooled.merge(metrics.Confusion().add(np.zeros(2, np.uint8), np.zeros(2, np.uint8)))
    with pytest.raises(ValueError, match="33 classes, expected 2..32"):
        metrics.Confusion(33)
    assert class_entry(12).name == "person" and class_entry(12).rgb == (255, 30, 150)
    assert class_entry(20).name == "class"


# ---------------------------------------------------------------------------------------------
# Region dynamic and the motion baseline


def test_dynamic_mask_covers_the_people_of_the_target_and_the_history(people):
    s = scenes_of(people / "tiny-people")[0]
    t = next(t for t in range(1, len(s)) if (s.labels[t] == PERSON).any())
    own = protocol.scene_dynamic_mask(s, [t], t)  # the identity warp: the target's people alone
    assert np.array_equal(own != 0, s.labels[t] == PERSON)
    more = protocol.scene_dynamic_mask(s, range(t + 1), t)
    assert (more >= own).all() and more.sum() >= own.sum()
    # The GROUND TRUTH of the history counts, not what the robot observed.
    v = scenes_of(people / "tiny-view-people")[0]
    assert not np.array_equal(v.observed, v.labels)
    direct = protocol.dynamic_mask([v.labels[h] for h in range(6)], [v.grid_to_world[h] for h in range(6)],
                                   v.labels[6], v.grid_to_world[6], v.voxel_size)
    assert np.array_equal(protocol.scene_dynamic_mask(v, range(6), 6), direct)


def forecasts(forecaster, s, steps=8):
    forecaster.use_classes(s.classes)
    forecaster.reset(tuple(s.labels.shape[1:]), s.voxel_size)
    out = []
    for t in range(steps):
        pose = (s.observed_cam_to_world[t], s.observed_grid_to_world[t])
        forecaster.observe(s.observed[t], pose)
        nxt = (s.observed_cam_to_world[t + 1], s.observed_grid_to_world[t + 1])
        out.append(forecaster.forecast(nxt))
    return out


def test_motion_moves_people_and_is_history_vote_without_them(people):
    s = scenes_of(people / "tiny-people")[0]
    mo, hv = forecasts(protocol.Motion(), s), forecasts(protocol.HistoryVote(), s)
    assert any(not np.array_equal(a, b) for a, b in zip(mo, hv))
    for a, b in zip(mo, hv):  # only person voxels are added to the vote's forecast
        diff = a != b
        assert (a[diff] == PERSON).all()
    # The people's components were matched and moved (a shift, not only copies in place).
    blobs = [protocol._person_blobs(s.labels[t], s.grid_to_world[t], s.voxel_size) for t in range(8)]
    assert any(protocol._distance(b[1], p[1]) < 1.0 for t in range(1, 8) for b in blobs[t]
               for p in blobs[t - 1])
    # Without person voxels: exactly history-vote.
    s.observed = np.where(s.labels == PERSON, 0, s.labels).astype(np.uint8)
    for a, b in zip(forecasts(protocol.Motion(), s), forecasts(protocol.HistoryVote(), s)):
        assert np.array_equal(a, b)


# ---------------------------------------------------------------------------------------------
# Python == C++


BOTH = ("history-vote", "motion")


@pytest.mark.parametrize("task,region,where,names", [
    ("next", "dynamic", "one", BOTH),
    ("next", "unseen", "one", ("motion",)),  # (motion runs history-vote's vote inside)
    ("autoregressive", "dynamic", "tiny-view-people/val", BOTH),
    ("autoregressive", "whole", "tiny-people/val", BOTH),
])
def test_python_baselines_equal_cpp_on_people(people, run_occwm_json, task, region, where, names):
    """occwm.evaluate's Python baselines (occwm.protocol: history-vote over 13 classes, motion,
    the dynamic and unseen masks) score exactly as `occwm eval --baseline ... --json`."""
    data = people / where
    spec = protocol.SPECS[task]
    units = [evaluate.Unit(s, 0, spec.frames_needed, False) for s in scenes_of(data)]
    rows = evaluate.python_baselines(list(names), task, units, region)
    for b in names:
        py = rows[b]
        cpp = run_occwm_json("eval", "--baseline", b, "--task", task, "--data", data, "--region", region,
                             "--json", "--threads", "1")
        assert cpp["region"] == py["region"] == region and cpp["method"] == py["method"] == b
        assert "person" in cpp["per_class_iou"] and "person" in py["per_class_iou"]
        assert_same_eval(py, cpp, task, b)
        if task != "next":
            assert py["per_class_iou"].keys() == cpp["per_class_iou"].keys()
            for n, v in py["per_class_iou"].items():
                assert (v is None and cpp["per_class_iou"][n] is None) or v == pytest.approx(
                    cpp["per_class_iou"][n], abs=1e-9), (b, n)
        if region == "dynamic":
            assert py["per_class_iou"]["person"] is not None
