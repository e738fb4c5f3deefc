"""Model files under a live mapping (docs/runtime.md, "Model files and memory maps").

The converter never rewrites an existing model file in place: it writes a temporary file and
renames it over the old one, so a process that has the old file mapped keeps its bytes (and its
inode), and a reader never sees a partial file. `--load copy` / Model.load(copy=True) holds the
bytes in memory, so even an in-place rewrite of the file leaves the loaded model as it was.
"""
from __future__ import annotations

import mmap
import os
import shutil

import numpy as np
import pytest


def convert(run_occwm, repo_root, out):
    run_occwm("convert", str(repo_root / "models" / "roboocc-small"), "-o", str(out))


def test_convert_replaces_by_rename_never_in_place(run_occwm, repo_root, tmp_path):
    out = tmp_path / "m.occwm"
    convert(run_occwm, repo_root, out)
    before = out.read_bytes()
    inode = os.stat(out).st_ino
    with open(out, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mapped:
        convert(run_occwm, repo_root, out)
        assert os.stat(out).st_ino != inode, "the converter rewrote the existing file in place"
        assert mapped[:] == before, "the old file's mapped bytes changed"
    assert out.read_bytes() == before  # deterministic conversion
    assert not [p.name for p in tmp_path.iterdir() if p.name != "m.occwm"], "a temporary file was left"


def test_failed_convert_leaves_the_existing_file(run_occwm, repo_root, tmp_path):
    out = tmp_path / "m.occwm"
    convert(run_occwm, repo_root, out)
    before = out.read_bytes()
    broken = tmp_path / "export"
    shutil.copytree(repo_root / "models" / "roboocc-small", broken)
    (broken / "model.json").write_text("{ not json")
    r = run_occwm("convert", str(broken), "-o", str(out), check=False)
    assert r.returncode == 1 and "model.json" in r.stderr
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["export", "m.occwm"]


def test_copy_load_is_immune_to_an_in_place_rewrite(run_occwm, repo_root, tmp_path):
    if not os.environ.get("OCCWM_RUNTIME_PYTHON"):
        pytest.importorskip("occwm_runtime", reason="the binding is not built")
    from occwm import runtime

    path = tmp_path / "m.occwm"
    shutil.copyfile(repo_root / "models" / "roboocc-small.occwm", path)
    lab = np.zeros((60, 60, 36), np.uint8)
    lab[:, :, 0] = 1
    eye = np.eye(4)

    def tokens(model):
        s = runtime.Session(model)
        s.observe(lab, (eye, eye))
        return s.predict((eye, eye), tokens=True)[1]

    copied, mapped = runtime.Model.load(str(path), copy=True), runtime.Model.load(str(path))
    want = tokens(copied)
    assert np.array_equal(tokens(mapped), want)
    with open(path, "r+b") as f:  # same inode, every byte overwritten
        f.write(b"\x5a" * os.path.getsize(path))
    assert np.array_equal(tokens(copied), want)
    # The mapped model now runs on whatever the file holds: documented, not a guarantee.
    assert not np.array_equal(tokens(mapped), want)
    os.truncate(path, 16)
    assert np.array_equal(tokens(copied), want)
