"""The CLI keeps stdout for data: logs and progress go to stderr, so a `--json` report parses
as it is (issue: `occwm bench --json` printed a log line before the JSON)."""
import json
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def scene(tmp_path_factory, occwm_bin):
    out = tmp_path_factory.mktemp("streams")
    subprocess.run([str(occwm_bin), "synth", "--split", "tiny", "--seed", "5", "--frames", "26",
                    "--out", str(out), "--quiet", "--threads", "1"], check=True)
    return sorted(out.glob("val/*.occseq"))[0]


def test_bench_json_is_pure_json_and_logs_go_to_stderr(occwm_bin, scene):
    r = subprocess.run([str(occwm_bin), "bench", "--model", str(REPO / "models" / "roboocc-small.occwm"),
                        "--sequence", str(scene), "--no-pytorch", "--threads", "1", "--warmup", "0",
                        "--reps", "1", "--load-reps", "1", "--json"],
                       check=True, capture_output=True, text=True)
    report = json.loads(r.stdout)  # nothing but the report on stdout
    assert report["runs"][0]["runtime"]
    assert "bench: runtime (fp32), 1 thread(s)" in r.stderr


def test_bench_without_a_sequence_generates_one(occwm_bin):
    r = subprocess.run([str(occwm_bin), "bench", "--model", str(REPO / "models" / "roboocc-small.occwm"),
                        "--no-pytorch", "--threads", "1", "--warmup", "0", "--reps", "1",
                        "--load-reps", "1", "--json"], check=True, capture_output=True, text=True)
    report = json.loads(r.stdout)
    assert report["sequence"].startswith("generated in memory")
    assert report["runtime"]["predict_ms_p50"] > 0


def test_eval_json_is_pure_json(occwm_bin, scene):
    r = subprocess.run([str(occwm_bin), "eval", "--baseline", "pose-warp", "--task", "next",
                        "--data", str(scene.parent.parent), "--json"],
                       check=True, capture_output=True, text=True)
    assert "iou" in json.loads(r.stdout)
