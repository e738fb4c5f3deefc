"""occwm.importers.occ_scannet on synthetic fixture pickles laid out like Occ-ScanNet and
EmbodiedOcc-ScanNet (docs/importing-real-data.md)."""
from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO_ROOT, structured_labels
from occwm import sequence as S
from occwm import stats as ST
from occwm.importers import occ_scannet as imp

K_1296 = np.array([[1170.0, 0.0, 647.5], [0.0, 1168.0, 483.5], [0.0, 0.0, 1.0]])
# OpenCV camera looking along world +y, x right = world +x, y down = world -z.
R_LOOK_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def pose(t, yaw=0.0):
    c, s = np.cos(yaw), np.sin(yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    m = np.eye(4)
    m[:3, :3] = rz @ R_LOOK_Y
    m[:3, 3] = t
    return m


def frame_dict(rng, n, k4=False):
    labels = structured_labels(rng, (60, 60, 36))
    labels[1, 2, 3] = 9  # an asymmetric marker: (x=1, y=2, z=3) if stored xyz
    k = K_1296.copy()
    if k4:
        k = np.eye(4)
        k[:3, :3] = K_1296
    return {
        "cam_pose": pose((2.4 + 0.05 * n, -0.6, 1.4), yaw=0.02 * n),
        "intrinsic": k,
        "voxel_origin": np.array([0.1 * n, 0.0, -0.05]),
        "target_1_4": labels,
        "target_1_16": labels[::4, ::4, ::4],
        "img": f"/home/author/data/posed_images/x/{n:05d}.jpg",
        "depth_gt": f"/home/author/data/posed_images/x/{n:05d}.png",
    }


def dump(path: Path, obj, protocol=4):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(pickle.dumps(obj, protocol=protocol))


@pytest.fixture
def dataset(tmp_path):
    """ROOT with two scenes (train: 4 frames, val: 3 frames), list files, and an EmbodiedOcc
    root with local_label overrides. Returns a dict of paths and the stored dicts."""
    rng = np.random.default_rng(0)
    root = tmp_path / "occscannet"
    eo = tmp_path / "embodiedocc"
    scenes = {"train": ("scene0001_00", [3, 0, 10, 1]), "val": ("scene0002_01", [2, 0, 1])}
    stored, overrides = {}, {}
    for split, (scene, numbers) in scenes.items():
        for i, n in enumerate(numbers):  # written out of order on purpose
            d = frame_dict(rng, n, k4=(i % 2 == 1))
            dump(root / "gathered_data" / scene / f"{n:05d}.pkl", d, protocol=2 + i % 4)
            stored[(scene, n)] = d
            local = structured_labels(rng, (60, 60, 36))
            local[4, 5, 6] = 11
            sub = "train" if split == "train" else "test"
            dump(eo / "streme_occ_new_package" / sub / f"{scene}_{n:05d}_new.pkl",
                 {"local_label": local, "mask_in_global": np.ones(5, bool)})
            overrides[(scene, n)] = local
    # Clutter the scene folder: non-frame files are ignored.
    (root / "gathered_data" / "scene0001_00" / "notes.txt").write_text("x")
    lists = tmp_path / "lists"
    lists.mkdir()
    (lists / "train.txt").write_text("# train scenes\nscene0001_00\n\n")
    (lists / "val.txt").write_text("scene0002_01\n")
    return {
        "root": root, "eo": eo, "lists": lists, "out": tmp_path / "out",
        "stored": stored, "overrides": overrides, "scenes": scenes,
    }


def run_import(ds, **kw):
    scenes = {"train": imp.read_scene_list(ds["lists"] / "train.txt"),
              "val": imp.read_scene_list(ds["lists"] / "val.txt")}
    kw.setdefault("zstd_level", 3)  # fast; the CLI test runs the default level
    kw.setdefault("axis_order", "xyz")  # the fixture's frames are random: auto would refuse them
    return imp.import_dataset(ds["root"], scenes, ds["out"], imp.ImportOptions(**kw))


def all_files(d: Path):
    return sorted(str(p.relative_to(d)) for p in d.rglob("*") if p.is_file()) if d.exists() else []


@pytest.mark.parametrize("axis_order", ["xyz", "yxz"])
def test_import_both_axis_orders(dataset, axis_order):
    files = run_import(dataset, axis_order=axis_order)
    out = dataset["out"]
    assert all_files(out) == ["train/scene0001_00.occseq", "val/scene0002_01.occseq"]
    assert files == [out / "train/scene0001_00.occseq", out / "val/scene0002_01.occseq"]
    for split, (scene, numbers) in dataset["scenes"].items():
        seq = S.read_sequence(out / split / f"{scene}.occseq")
        assert seq.scene_id == scene and seq.split == split
        assert f"axis order {axis_order}" in seq.source
        assert [f.index for f in seq.frames] == sorted(numbers)
        for f in seq.frames:
            d = dataset["stored"][(scene, f.index)]
            t = d["target_1_4"]
            want = t if axis_order == "xyz" else t.transpose(1, 0, 2)
            assert np.array_equal(f.labels, want)
            marker = (1, 2, 3) if axis_order == "xyz" else (2, 1, 3)
            assert f.labels[marker] == 9
            assert (f.labels == 255).sum() == (t == 255).sum() > 0  # unknown kept
            assert np.array_equal(f.cam_to_world, d["cam_pose"].astype(np.float32))
            g = np.eye(4, dtype=np.float32)
            g[:3, 3] = d["voxel_origin"]
            assert np.array_equal(f.grid_to_world, g)
            k = f.intrinsics
            assert (k.width, k.height) == (640, 480)
            assert k.fx == pytest.approx(1170.0 * 640 / 1296, rel=1e-6)
            assert k.fy == pytest.approx(1168.0 * 480 / 968, rel=1e-6)
            assert k.cx == pytest.approx(647.5 * 640 / 1296, rel=1e-6)
            assert k.cy == pytest.approx(483.5 * 480 / 968, rel=1e-6)
            assert f.in_view is not None and 0 < f.in_view.mean() < 1


def test_in_view_is_the_camera_frustum(dataset):
    run_import(dataset, axis_order="xyz")
    f = S.read_sequence(dataset["out"] / "train/scene0001_00.occseq").frames[0]
    mask = imp.frustum_mask(f.cam_to_world, f.grid_to_world, f.intrinsics)
    assert np.array_equal(mask, f.in_view)
    # Camera at x ~ 2.4 m looking along +y from y = -0.6: the voxel straight ahead is in view,
    # the far left/right columns near the camera are not.
    ox = f.grid_to_world[0, 3]
    i_centre = int((2.4 - ox) / 0.08)
    k_eye = int((1.4 + 0.05) / 0.08)
    assert f.in_view[i_centre, 30, k_eye]
    assert not f.in_view[0, 0, k_eye] and not f.in_view[59, 0, k_eye]
    run_import(dataset, axis_order="xyz", in_view="none")
    assert S.read_sequence(dataset["out"] / "train/scene0001_00.occseq").frames[0].in_view is None


def test_embodiedocc_labels_override(dataset):
    run_import(dataset, axis_order="xyz", embodiedocc=dataset["eo"])
    for split, (scene, numbers) in dataset["scenes"].items():
        seq = S.read_sequence(dataset["out"] / split / f"{scene}.occseq")
        assert "EmbodiedOcc" in seq.source
        for f in seq.frames:
            assert np.array_equal(f.labels, dataset["overrides"][(scene, f.index)])
            # pose and grid still from gathered_data
            d = dataset["stored"][(scene, f.index)]
            assert np.array_equal(f.cam_to_world, d["cam_pose"].astype(np.float32))
    run_import(dataset, axis_order="xyz", embodiedocc=dataset["eo"], embodiedocc_axis_order="yxz")
    f = S.read_sequence(dataset["out"] / "val/scene0002_01.occseq").frames[0]
    assert f.labels[5, 4, 6] == 11


def test_cli_end_to_end(dataset):
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT / "tools" / "python"))
    cmd = [sys.executable, "-m", "occwm.importers.occ_scannet", "--root", dataset["root"],
           "--scenes-train", dataset["lists"] / "train.txt",
           "--scenes-val", dataset["lists"] / "val.txt", "--out", dataset["out"],
           "--axis-order", "xyz", "--embodiedocc", dataset["eo"]]
    r = subprocess.run(list(map(str, cmd)), capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "wrote 2 sequence files" in r.stdout
    assert all_files(dataset["out"]) == ["train/scene0001_00.occseq", "val/scene0002_01.occseq"]
    # A bad input: exit status 1 and a message naming the file.
    bad = dataset["root"] / "gathered_data" / "scene0002_01" / "00001.pkl"
    dump(bad, {"cam_pose": np.eye(4)})
    r = subprocess.run(list(map(str, cmd)), capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 1
    assert str(bad) in r.stderr and "missing key 'intrinsic'" in r.stderr


def test_cpp_reads_the_imported_files(dataset, run_occwm_json):
    run_import(dataset, axis_order="yxz")
    cpp = run_occwm_json("stats", dataset["out"], "--json")
    assert cpp["sequences"] == 2 and cpp["frames"] == 7
    assert set(cpp["splits"]) == {"train", "val"}
    py = ST.compute_stats_files(S.list_sequence_files(dataset["out"] / "train")).to_json()
    assert cpp["splits"]["train"]["voxels"] == py["voxels"]
    assert cpp["splits"]["train"]["unknown_fraction"] == pytest.approx(py["unknown_fraction"])
    assert cpp["splits"]["train"]["in_view"]["in_view_fraction"] == pytest.approx(
        py["in_view"]["in_view_fraction"])


# ------------------------------------------------------------------------------------------
# Bad inputs: a clear error naming the file, and no output file for that scene


def _frame_path(ds, n=1, scene="scene0002_01"):
    return ds["root"] / "gathered_data" / scene / f"{n:05d}.pkl"


def _mutate(ds, change, n=1):
    p = _frame_path(ds, n)
    d = pickle.loads(p.read_bytes())
    change(d)
    dump(p, d)
    return p


def _pose_scaled(d):
    d["cam_pose"] = d["cam_pose"].copy()
    d["cam_pose"][:3, :3] *= 2.0


def _pose_nan(d):
    d["cam_pose"] = d["cam_pose"].copy()
    d["cam_pose"][0, 3] = np.nan


def _set(key, value):
    def change(d):
        d[key] = value
    return change


def _label(value, dtype=np.uint8):
    def change(d):
        t = d["target_1_4"].astype(dtype)
        t[7, 8, 9] = value
        d["target_1_4"] = t
    return change


BAD_CASES = {
    "missing key": (lambda d: d.pop("voxel_origin"), ["missing key 'voxel_origin'"]),
    "labels wrong shape": (_set("target_1_4", np.zeros((60, 60, 35), np.uint8)),
                           ["'target_1_4' has shape (60, 60, 35)"]),
    "labels 1/16 instead": (_set("target_1_4", np.zeros((15, 15, 9), np.uint8)), ["shape"]),
    "label 12": (_label(12), ["label 12", "(7, 8, 9)", "0..11 or 255"]),
    "label -1": (_label(-1, np.int16), ["label -1"]),
    "label 254": (_label(254), ["label 254"]),
    "non-integer label": (_label(2.5, np.float32), ["non-integer"]),
    "string labels": (_set("target_1_4", np.full((60, 60, 36), "a")), ["dtype"]),
    "non-rigid pose": (_pose_scaled, ["'cam_pose' is not a rigid transform", "orthonormal"]),
    "nan pose": (_pose_nan, ["not a rigid transform", "not finite"]),
    "pose wrong shape": (_set("cam_pose", np.eye(3)), ["'cam_pose' has shape (3, 3)"]),
    "intrinsic wrong shape": (_set("intrinsic", np.eye(2)), ["'intrinsic' has shape (2, 2)"]),
    "intrinsic negative": (_set("intrinsic", -K_1296), ["not a valid camera matrix"]),
    "origin wrong size": (_set("voxel_origin", np.zeros(2)), ["'voxel_origin' must be 3"]),
}


@pytest.mark.parametrize("case", list(BAD_CASES))
def test_bad_frame_gives_a_clear_error_and_no_output(dataset, case):
    change, fragments = BAD_CASES[case]
    p = _mutate(dataset, change)
    with pytest.raises(imp.ImportDataError) as ei:
        run_import(dataset, axis_order="xyz")
    msg = str(ei.value)
    assert msg.startswith(str(p) + ": "), msg
    for f in fragments:
        assert f in msg, msg
    # The train scene came first and is complete; the broken val scene left nothing at all.
    assert all_files(dataset["out"]) == ["train/scene0001_00.occseq"]


def test_keep_going_converts_the_rest_and_reports(dataset):
    _mutate(dataset, _label(40))
    scenes = {"train": ["scene0001_00"], "val": ["scene0002_01"]}
    with pytest.raises(imp.ImportDataError, match="1 scene\\(s\\) failed"):
        imp.import_dataset(dataset["root"], scenes, dataset["out"],
                           imp.ImportOptions(zstd_level=3, axis_order="xyz"), keep_going=True)
    assert all_files(dataset["out"]) == ["train/scene0001_00.occseq"]


def test_not_a_dict_and_truncated_pickles(dataset):
    p = _frame_path(dataset)
    dump(p, [1, 2, 3])
    with pytest.raises(imp.ImportDataError, match="expected a dict"):
        run_import(dataset)
    p.write_bytes(pickle.dumps({"a": np.zeros(10)})[:20])
    with pytest.raises(imp.ImportDataError, match="not a loadable pickle"):
        run_import(dataset)
    assert not (dataset["out"] / "val").exists()


class _Evil:
    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (os.system, (f"touch {self.path}",))


def test_pickles_with_code_are_refused_without_running_it(dataset, tmp_path):
    marker = tmp_path / "pwned"
    p = _frame_path(dataset)
    d = pickle.loads(p.read_bytes())
    d["extra"] = _Evil(marker)
    dump(p, d)
    with pytest.raises(imp.ImportDataError) as ei:
        run_import(dataset)
    assert "refusing to load global" in str(ei.value) and str(p) in str(ei.value)
    assert not marker.exists()


def test_embodiedocc_problems(dataset):
    eo_file = (dataset["eo"] / "streme_occ_new_package" / "test" / "scene0002_01_00001_new.pkl")
    eo_file.unlink()
    with pytest.raises(imp.ImportDataError, match="missing EmbodiedOcc label file") as ei:
        run_import(dataset, embodiedocc=dataset["eo"])
    assert "scene0002_01_00001_new.pkl" in str(ei.value)
    dump(eo_file, {"local_label": np.full((60, 60, 36), 77, np.uint8)})
    with pytest.raises(imp.ImportDataError) as ei:
        run_import(dataset, embodiedocc=dataset["eo"])
    assert str(ei.value).startswith(str(eo_file)) and "'local_label' has label 77" in str(ei.value)
    dump(eo_file, {"labels": np.zeros((60, 60, 36), np.uint8)})
    with pytest.raises(imp.ImportDataError, match="missing key 'local_label'"):
        run_import(dataset, embodiedocc=dataset["eo"])
    assert not (dataset["out"] / "val").exists()


def test_scene_list_problems(dataset, tmp_path):
    lst = tmp_path / "bad.txt"
    lst.write_text("scene0001_00\nscene0001_00\n")
    with pytest.raises(imp.ImportDataError, match="listed twice"):
        imp.read_scene_list(lst)
    lst.write_text("../etc\n")
    with pytest.raises(imp.ImportDataError, match="not a scene name"):
        imp.read_scene_list(lst)
    with pytest.raises(imp.ImportDataError, match="cannot read scene list"):
        imp.read_scene_list(tmp_path / "nope.txt")
    with pytest.raises(imp.ImportDataError, match="in both train and val"):
        imp.import_dataset(dataset["root"], {"train": ["scene0001_00"], "val": ["scene0001_00"]},
                           dataset["out"])
    with pytest.raises(imp.ImportDataError, match="no such scene directory"):
        imp.import_dataset(dataset["root"], {"val": ["scene9999_00"]}, dataset["out"])
    with pytest.raises(imp.ImportDataError, match="gathered_data: no such directory"):
        imp.import_dataset(tmp_path / "nowhere", {"val": ["x"]}, dataset["out"])
    assert all_files(dataset["out"]) == []


def test_axis_order_evidence_prefers_the_true_order(tmp_path):
    """The diagnostic: labels whose occupied voxels all lie in the camera's frustum when read
    in the true order score higher for that order."""
    root = tmp_path / "r"
    d = frame_dict(np.random.default_rng(1), 0)
    d["cam_pose"] = pose((0.5, -0.2, 1.4), yaw=-0.5)  # looking towards +x+y, off-centre
    d["voxel_origin"] = np.zeros(3)
    k = imp._intrinsics(d["intrinsic"], Path("k"), imp.ImportOptions())
    g = np.eye(4, dtype=np.float32)
    view = imp.frustum_mask(d["cam_pose"].astype(np.float32), g, k)
    labels = np.zeros((60, 60, 36), np.uint8)
    labels[view & (np.random.default_rng(2).random(view.shape) < 0.05)] = 5
    d["target_1_4"] = labels.transpose(1, 0, 2)  # stored [y, x, z]
    dump(root / "gathered_data" / "s" / "00000.pkl", d)
    ev = imp.axis_order_evidence(root, "s")
    assert ev["yxz"] == 1.0 and ev["xyz"] < 0.9


# --axis-order auto (issue 13 part 8): decided by cross-frame consistency.
def consistent_scene(root: Path, scene: str, stored: str, frames: int = 5, step=(2, 1), seed=4):
    """A static world seen by a grid that moves `step` voxels (x, y) per frame; each frame's
    labels are the world's crop, stored [x][y][z] ('xyz') or [y][x][z] ('yxz')."""
    rng = np.random.default_rng(seed)
    world = structured_labels(rng, (60 + step[0] * frames, 60 + step[1] * frames, 36))
    world[:, :, 30:] = 255  # unknown ceiling band
    for n in range(frames):
        x0, y0 = step[0] * n, step[1] * n
        labels = np.ascontiguousarray(world[x0:x0 + 60, y0:y0 + 60, :])
        d = frame_dict(rng, n)
        d["voxel_origin"] = np.array([x0 * 0.08, y0 * 0.08, 0.0])
        d["target_1_4"] = labels if stored == "xyz" else labels.transpose(1, 0, 2).copy()
        dump(root / "gathered_data" / scene / f"{n:05d}.pkl", d)
    return world


@pytest.mark.parametrize("stored", ["xyz", "yxz"])
def test_axis_order_auto_picks_the_stored_order(tmp_path, stored):
    root = tmp_path / "r"
    consistent_scene(root, "scene0005_00", stored)
    ev = imp.axis_order_consistency(root, "scene0005_00")
    other = "yxz" if stored == "xyz" else "xyz"
    assert ev["pairs"] == 4 and ev["iou"][stored] > 99.0 and ev["iou"][other] < ev["iou"][stored] - 20
    logs = []
    files = imp.import_dataset(root, {"val": ["scene0005_00"]}, tmp_path / "out",
                               imp.ImportOptions(zstd_level=3), log=logs.append)  # default: auto
    seq = S.read_sequence(files[0])
    assert f"axis order {stored}; auto: pose-warp IoU" in seq.source
    assert any(f"axis order of target_1_4: {stored}" in m for m in logs)
    # The imported labels are the world read the right way round, whichever way it was stored.
    direct = S.read_sequence(imp.import_dataset(
        root, {"val": ["scene0005_00"]}, tmp_path / "out2",
        imp.ImportOptions(zstd_level=3, axis_order=stored))[0])
    assert all(np.array_equal(a.labels, b.labels) for a, b in zip(seq.frames, direct.frames))


def test_axis_order_auto_refuses_ambiguous_evidence(tmp_path):
    root = tmp_path / "r"
    consistent_scene(root, "still", "xyz", step=(0, 0))  # the grid never moves
    with pytest.raises(imp.ImportDataError, match="no two consecutive frames whose grids moved"):
        imp.import_dataset(root, {"val": ["still"]}, tmp_path / "out", imp.ImportOptions())
    consistent_scene(root, "diag", "xyz", step=(1, 1))  # a diagonal shift looks the same both ways
    with pytest.raises(imp.ImportDataError, match="less than 10 points apart; pass --axis-order"):
        imp.import_dataset(root, {"val": ["diag"]}, tmp_path / "out", imp.ImportOptions())
    assert not (tmp_path / "out").exists() or all_files(tmp_path / "out") == []
    # An explicit order is still taken as given.
    assert imp.import_dataset(root, {"val": ["diag"]}, tmp_path / "out",
                              imp.ImportOptions(axis_order="yxz", zstd_level=3))


def test_axis_order_auto_is_the_cli_default_and_reported(tmp_path, capsys):
    root = tmp_path / "r"
    consistent_scene(root, "scene0006_00", "yxz")
    lists = tmp_path / "val.txt"
    lists.write_text("scene0006_00\n")
    assert imp.main(["--root", str(root), "--scenes-val", str(lists), "--out", str(tmp_path / "o")]) == 0
    assert "axis order yxz; auto" in S.read_sequence(tmp_path / "o" / "val" / "scene0006_00.occseq").source
    assert imp.main(["--root", str(root), "--report-axis-order", "scene0006_00"]) == 0
    out = capsys.readouterr().out
    assert "pose-warp IoU between consecutive frames" in out and "auto would choose: yxz" in out
