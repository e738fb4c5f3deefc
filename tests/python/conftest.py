"""Shared pytest fixtures for occwm's Python tests.

ctest runs this suite with PYTHONPATH=tools/python, OCCWM_BIN = the built `occwm` CLI and
OCCWM_SOURCE_DIR = the repository root (tests/python/CMakeLists.txt). Run by hand:

    PYTHONPATH=tools/python /usr/bin/python3 -m pytest -q tests/python
    OCCWM_BIN=build-py/tools/cli/occwm PYTHONPATH=tools/python /usr/bin/python3 -m pytest ...

Fixtures here are generic (paths, the CLI, synthetic sequences); test-specific helpers live in
their test modules.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO_ROOT = Path(os.environ.get("OCCWM_SOURCE_DIR", Path(__file__).resolve().parents[2]))
_PY_DIR = REPO_ROOT / "tools" / "python"
if str(_PY_DIR) not in sys.path:
    sys.path.insert(0, str(_PY_DIR))

from occwm import sequence as occseq  # noqa: E402


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


def occwm_bin_path() -> Path:
    env = os.environ.get("OCCWM_BIN")
    return Path(env) if env else REPO_ROOT / "build" / "tools" / "cli" / "occwm"


@pytest.fixture(scope="session")
def occwm_bin() -> Path:
    """The built `occwm` CLI. Fails (does not skip) when it is missing: the cross-language
    checks are part of the suite."""
    p = occwm_bin_path()
    if not (p.is_file() and os.access(p, os.X_OK)):
        pytest.fail(
            f"occwm CLI not found at {p}: build it (e.g. `cmake -S . -B build -G Ninja && "
            "ninja -C build occwm`) or set OCCWM_BIN to its path",
            pytrace=False,
        )
    return p


@pytest.fixture(scope="session")
def run_occwm(occwm_bin):
    """run_occwm(*args, check=True) -> CompletedProcess (text). With check, a non-zero exit
    fails the test showing the command and its stderr."""

    def run(*args, check: bool = True, timeout: float = 120):
        cmd = [str(occwm_bin), *map(str, args)]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        if check and r.returncode != 0:
            pytest.fail(
                f"`{' '.join(cmd)}` exited {r.returncode}\nstdout:\n{r.stdout}\nstderr:\n{r.stderr}",
                pytrace=False,
            )
        return r

    return run


@pytest.fixture(scope="session")
def run_occwm_json(run_occwm):
    def run(*args):
        r = run_occwm(*args)
        try:
            return json.loads(r.stdout)
        except json.JSONDecodeError:
            pytest.fail(f"occwm {' '.join(map(str, args))}: stdout is not JSON:\n{r.stdout}")

    return run


def structured_labels(
    rng: np.random.Generator,
    dims=(60, 60, 36),
    classes=tuple(range(1, 12)),
    unknown_fraction: float = 0.5,
) -> np.ndarray:
    """Random but room-like labels: a floor, two walls, a few boxes of the given classes,
    empty elsewhere, then a random smooth-ish unknown (255) region."""
    dx, dy, dz = dims
    lab = np.zeros(dims, dtype=np.uint8)
    if 2 in classes:
        lab[:, :, : max(1, dz // 18)] = 2
    if 3 in classes:
        lab[: max(1, dx // 20), :, :] = 3
        lab[:, -max(1, dy // 20) :, :] = 3
    if 1 in classes:
        lab[:, :, -1] = 1
    for c in [c for c in classes if c not in (1, 2, 3)]:
        for _ in range(int(rng.integers(1, 3))):
            size = rng.integers(2, max(3, min(dims) // 3), size=3)
            lo = [int(rng.integers(0, max(1, d - s))) for d, s in zip(dims, size)]
            lab[lo[0] : lo[0] + size[0], lo[1] : lo[1] + size[1], lo[2] : lo[2] + size[2]] = c
    # Unknown: a random half-space plus speckle.
    if unknown_fraction > 0:
        ii, jj, kk = np.meshgrid(*(np.arange(d) for d in dims), indexing="ij")
        n = rng.normal(size=3)
        proj = ii * n[0] + jj * n[1] + kk * n[2]
        thr = np.quantile(proj, 1 - unknown_fraction * 0.9)
        unk = proj > thr
        unk |= rng.random(dims) < unknown_fraction * 0.1
        lab[unk] = 255
    return lab


def random_rigid(rng: np.random.Generator, scale: float = 2.0) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = rng.normal(size=3) * scale
    return m.astype(np.float32)


def make_sequence(
    seed: int = 0,
    frames: int = 3,
    dims=(60, 60, 36),
    classes=tuple(range(1, 12)),
    in_view: str = "some",  # "all" | "some" | "none"
    scene_id: str = "scene_test",
    split: str = "val",
) -> occseq.Sequence:
    """A synthetic sequence with structured random labels (incl. 255), random rigid poses and,
    depending on in_view, in-view masks on all / some (every other) / no frames."""
    rng = np.random.default_rng(seed)
    out = []
    for t in range(frames):
        lab = structured_labels(rng, dims, classes)
        mask = None
        if in_view == "all" or (in_view == "some" and t % 2 == 0):
            mask = rng.random(dims) < 0.4
        k = occseq.Intrinsics(577.0 + t, 578.5, 319.5, 239.5 + 0.25 * t, 640, 480)
        out.append(occseq.Frame(t, lab, random_rigid(rng), random_rigid(rng), k, mask))
    return occseq.Sequence(
        scene_id=scene_id,
        split=split,
        source=f"pytest synthetic seed={seed}",
        grid=occseq.GridSpec(dims, 0.08),
        classes=occseq.default_classes(),
        frames=out,
    )


@pytest.fixture
def sequence_factory():
    """make_sequence(seed=0, frames=3, dims=(60, 60, 36), classes=1..11, in_view='some', ...)."""
    return make_sequence


def assert_same_eval(py: dict, cpp: dict, task: str, method: str) -> None:
    """A Python evaluation result equals `occwm eval --json`'s: the same counts; next-state the
    same numbers; autoregressive the same per-step and pooled numbers, the averages over the steps
    to 1e-9 (summed in another order)."""
    for k in ("voxels", "frames_evaluated", "absent_classes"):
        assert py[k] == cpp[k], (method, k, py[k], cpp[k])
    if task == "next":
        for k in ("iou", "miou", "per_class_iou"):
            assert py[k] == cpp[k], (method, k, py[k], cpp[k])
        return
    assert len(py["steps"]) == len(cpp["steps"]) == 6
    for a, c in zip(py["steps"], cpp["steps"]):
        for k in ("iou", "miou", "per_class_iou", "voxels"):
            assert a[k] == c[k], (method, a["step"], k)
    for k in ("iou", "miou", "per_class_iou"):
        assert py["pooled"][k] == cpp["pooled"][k], (method, k)
    assert py["iou"] == pytest.approx(cpp["iou"], abs=1e-9)
    assert py["miou"] == pytest.approx(cpp["miou"], abs=1e-9)
