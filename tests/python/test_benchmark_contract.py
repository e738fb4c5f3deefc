"""The foundation's contract as other code and checks use it, through the built CLI:
`occwm synth` is byte-reproducible, `occwm stats --json` has its keys and the statistics land in
the real data's windows, `occwm eval --baseline ... --json` has its keys, and the Python reader
agrees with the C++ statistics on generated files."""
import json
import math
from pathlib import Path

import pytest

from occwm import classes, sequence
from occwm.metrics import Confusion, score



@pytest.fixture(scope="module")
def tiny(tmp_path_factory, run_occwm):
    out = tmp_path_factory.mktemp("tiny") / "a"
    run_occwm("synth", "--split", "tiny", "--seed", "11", "--out", out, "--quiet", timeout=600)
    return out


def test_synth_same_seed_same_bytes(tiny, tmp_path, run_occwm):
    again = tmp_path / "b"
    run_occwm("synth", "--split", "tiny", "--seed", "11", "--out", again, "--quiet", "--threads", "1",
              timeout=600)
    files = sorted(p.relative_to(tiny) for p in tiny.rglob("*.occseq"))
    assert len(files) == 6 and {f.parts[0] for f in files} == {"train", "val"}
    for f in files:
        assert (tiny / f).read_bytes() == (again / f).read_bytes(), f


def test_synth_other_seed_other_scenes(tiny, tmp_path, run_occwm):
    other = tmp_path / "c"
    run_occwm("synth", "--split", "tiny", "--seed", "12", "--out", other, "--quiet", "--frames", "5",
              timeout=600)
    a = sequence.read_sequence(tiny / "val" / sorted(p.name for p in (tiny / "val").iterdir())[0])
    b = sequence.read_sequence(other / "val" / sorted(p.name for p in (other / "val").iterdir())[0])
    assert not (a.frames[0].labels == b.frames[0].labels).all()


def test_stats_json_contract_and_windows(tiny, run_occwm_json):
    s = run_occwm_json("stats", tiny, "--json")
    for key in ("frames", "unknown_fraction", "empty_fraction_of_known", "class_share_of_occupied"):
        assert key in s, key
    assert s["frames"] == 600
    assert set(s["class_share_of_occupied"]) == set(classes.CLASS_NAMES[1:])
    assert math.isclose(sum(s["class_share_of_occupied"].values()), 1.0, abs_tol=1e-6)
    # Plausibility on 6 scenes; the acceptance windows are checked on mini val below.
    assert 0.35 <= s["unknown_fraction"] <= 0.85, s["unknown_fraction"]
    assert 0.85 <= s["empty_fraction_of_known"] <= 0.98, s["empty_fraction_of_known"]


def test_mini_val_statistics_in_the_real_windows(tmp_path, run_occwm, run_occwm_json):
    """The acceptance check of the benchmark: mini val (16 scenes) against the real data's
    windows (unknown 0.45-0.75 of all voxels, empty 0.88-0.97 of known), every class present
    in both splits. Takes about 2 minutes on 2 cores."""
    out = tmp_path / "mini"
    run_occwm("synth", "--split", "mini", "--seed", "1", "--out", out, "--quiet", timeout=1200)
    s = run_occwm_json("stats", out, "--json")
    for split in ("train", "val"):
        shares = s["splits"][split]["class_share_of_occupied"]
        assert all(v > 0 for v in shares.values()), (split, shares)
    val = s["splits"]["val"]
    assert 0.45 <= val["unknown_fraction"] <= 0.75, val["unknown_fraction"]
    assert 0.88 <= val["empty_fraction_of_known"] <= 0.97, val["empty_fraction_of_known"]


def test_python_reader_matches_cpp_stats(tiny, run_occwm_json):
    val = tiny / "val"
    s = run_occwm_json("stats", val, "--json")
    unknown = known = empty = 0
    for p in sequence.list_sequence_files(val):
        for f in sequence.read_sequence(p).frames:
            unknown += int((f.labels == 255).sum())
            known += int((f.labels != 255).sum())
            empty += int((f.labels == 0).sum())
    assert s["unknown_fraction"] == pytest.approx(unknown / (unknown + known), abs=1e-12)
    assert s["empty_fraction_of_known"] == pytest.approx(empty / known, abs=1e-12)


@pytest.mark.parametrize("baseline", ["copy-last", "pose-warp"])
@pytest.mark.parametrize("task", ["next", "autoregressive"])
def test_eval_baseline_json_contract(tiny, run_occwm_json, baseline, task):
    r = run_occwm_json("eval", "--baseline", baseline, "--task", task, "--data", tiny, "--json")
    assert r["task"] == task
    for key in ("iou", "miou", "per_class_iou"):
        assert key in r, key
    assert 0.0 <= r["iou"] <= 100.0 and 0.0 <= r["miou"] <= 100.0
    assert len(r["per_class_iou"]) == 11
    if task == "autoregressive":
        assert [s["step"] for s in r["steps"]] == [1, 2, 3, 4, 5, 6]
        for s in r["steps"]:
            assert 0.0 <= s["iou"] <= 100.0 and "miou" in s
        assert r["iou"] == pytest.approx(sum(s["iou"] for s in r["steps"]) / 6)


def test_copy_last_next_matches_python_metrics(tiny, run_occwm_json):
    """The C++ protocol + metrics against an independent Python computation of copy-last."""
    r = run_occwm_json("eval", "--baseline", "copy-last", "--task", "next", "--data", tiny, "--json")
    conf = Confusion()
    for p in sequence.list_sequence_files(tiny / "val"):
        frames = sequence.read_sequence(p).frames
        for t in range(16):
            pred = frames[t].labels.copy()
            pred[pred == 255] = 0
            conf.add(frames[t + 1].labels, pred)
    py = score(conf)
    assert r["iou"] == pytest.approx(100.0 * py.iou, abs=1e-9)
    assert r["miou"] == pytest.approx(100.0 * py.miou, abs=1e-9)
