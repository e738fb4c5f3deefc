"""Import Occ-ScanNet (and optionally EmbodiedOcc-ScanNet labels) into .occseq files.

    /usr/bin/python3 -m occwm.importers.occ_scannet --root ROOT \\
        --scenes-train train.txt --scenes-val val.txt --out OUT \\
        [--axis-order auto|yxz|xyz] [--embodiedocc ROOT2] [--in-view frustum|none]

Reads ROOT/gathered_data/<scene>/<NNNNN>.pkl (one pickle per frame) for every scene named in
the two lists (one scene per line; blank lines and '#' comments ignored) and writes
OUT/train/<scene>.occseq and OUT/val/<scene>.occseq. See docs/importing-real-data.md.

SECURITY: the input is Python pickles, a format that can run arbitrary code when loaded. This
importer is meant for trusted local copies of the data sets. As a precaution it loads pickles
with a restricted unpickler that only allows numpy array/scalar reconstruction and a few inert
builtins; anything else (including torch tensors) is refused with an error naming the global.

Per frame pickle (keys used):
- cam_pose: 4x4 camera-to-world, OpenCV camera axes (x right, y down, z forward).
- intrinsic: colour camera K (3x3, or 4x4 with K top-left) at 1296x968, rescaled to 640x480
  (fx' = fx * 640/1296, cx' = cx * 640/1296, fy' = fy * 480/968, cy' = cy * 480/968).
- voxel_origin: (3,) world coordinate of the grid's minimum corner; the grid is axis-aligned with
  the world, so grid_to_world = translation(voxel_origin).
- target_1_4: 60x60x36 labels (0 empty, 1..11 classes, 255 unknown), stored either [x, y, z]
  (--axis-order xyz) or [y, x, z] (--axis-order yxz, transposed (1, 0, 2) on import). The
  default, --axis-order auto, decides from the data: consecutive frames of the first listed
  scene, warped into each other by their grid poses, agree far better under the right reading
  (an x/y transpose scrambles the shift between them); an import whose evidence is ambiguous
  (frames that do not move, readings within AUTO_MARGIN IoU points) is refused with a message
  asking for an explicit order.
With --embodiedocc ROOT2, labels come instead from
ROOT2/streme_occ_new_package/{train|test}/<scene>_<NNNNN>_new.pkl key local_label (same label
values; its own axis order option --embodiedocc-axis-order defaults to --axis-order).

Frames are sorted by their number NNNNN, which becomes Frame.index. Unknown (255) is kept.
Any problem (missing key, wrong shape, bad label, non-rigid pose, ...) raises ImportDataError
naming the file and the problem; a scene's file is written atomically only once all of its
frames have been converted, so no partial output file is ever left.
"""
from __future__ import annotations

import argparse
import importlib
import io
import pickle
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from occwm import classes as C
from occwm.sequence import (
    FormatError,
    Frame,
    Intrinsics,
    Sequence,
    rigid_transform_problem,
    write_sequence,
)

__all__ = [
    "ImportDataError",
    "ImportOptions",
    "restricted_load",
    "read_scene_list",
    "list_frames",
    "convert_frame",
    "convert_scene",
    "import_dataset",
    "frustum_mask",
    "main",
]

SOURCE_SIZE = (1296, 968)  # Occ-ScanNet colour camera (width, height)
TARGET_SIZE = (640, 480)  # what the loaders rescale K to
AXIS_ORDERS = ("xyz", "yxz")
AXIS_CHOICES = ("auto", *AXIS_ORDERS)
DEFAULT_AXIS_ORDER = "auto"
# --axis-order auto: the reading whose consecutive frames agree better under pose-warp wins, if
# it leads by this many IoU points (percent) over at least one pair of frames that moved.
AUTO_MARGIN = 10.0
AUTO_PAIRS = 6
IN_VIEW_MODES = ("frustum", "none")
SPLITS = ("train", "val")
# EmbodiedOcc's streme_occ_new_package sub-folders; val scenes live under test/.
EMBODIEDOCC_DIRS = {"train": ("train", "test"), "val": ("test", "train")}

_FRAME_RE = re.compile(r"^(\d+)\.pkl$")
_SCENE_RE = re.compile(r"^[A-Za-z0-9_.\-]+$")


class ImportDataError(ValueError):
    """Input data the importer refuses; the message names the file and the problem."""


# ---------------------------------------------------------------------------------------------
# Restricted pickle loading

# The globals a pickle of numpy arrays, numpy scalars and plain containers needs. numpy >= 2
# writes numpy._core where this numpy has numpy.core (and the reverse); both are accepted.
_ALLOWED = {
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"),
    ("numpy.core.numeric", "_frombuffer"),
    ("numpy", "ndarray"),
    ("numpy", "dtype"),
    ("numpy", "matrix"),
    ("builtins", "set"),
    ("builtins", "frozenset"),
    ("builtins", "complex"),
    ("builtins", "bytearray"),
    ("collections", "OrderedDict"),
    ("_codecs", "encode"),  # protocol-2 pickles of bytes
}


class _RestrictedUnpickler(pickle.Unpickler):
    def find_class(self, module, name):
        canonical = module.replace("numpy._core", "numpy.core")
        if module == "__builtin__":  # Python 2 pickles
            canonical = "builtins"
        if (canonical, name) not in _ALLOWED:
            raise pickle.UnpicklingError(
                f"refusing to load global {module}.{name} (only numpy arrays and plain data "
                "are allowed)"
            )
        for candidate in (canonical, canonical.replace("numpy.core", "numpy._core")):
            try:
                return getattr(importlib.import_module(candidate), name)
            except (ImportError, AttributeError):
                continue
        raise pickle.UnpicklingError(f"cannot find {module}.{name} in this numpy")


def restricted_load(path) -> object:
    """Loads a pickle allowing only numpy arrays/scalars and plain Python data."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise ImportDataError(f"{p}: cannot read ({e.strerror or e})") from None
    try:
        return _RestrictedUnpickler(io.BytesIO(data), encoding="latin1").load()
    except Exception as e:  # truncated or hostile pickles raise all sorts of errors
        raise ImportDataError(f"{p}: not a loadable pickle ({type(e).__name__}: {e})") from None


# ---------------------------------------------------------------------------------------------
# Conversion


@dataclass
class ImportOptions:
    axis_order: str = DEFAULT_AXIS_ORDER
    embodiedocc: Path | None = None
    embodiedocc_axis_order: str | None = None  # None: same as axis_order
    in_view: str = "frustum"
    source_size: tuple[int, int] = SOURCE_SIZE
    target_size: tuple[int, int] = TARGET_SIZE
    zstd_level: int = 9
    axis_note: str = ""  # how an 'auto' order was decided (written into the files' source)

    def __post_init__(self):
        if self.axis_order not in AXIS_CHOICES:
            raise ValueError(f"axis order must be one of {AXIS_CHOICES}, not {self.axis_order!r}")
        if self.embodiedocc_axis_order is None:
            self.embodiedocc_axis_order = self.axis_order
        if self.embodiedocc_axis_order not in AXIS_CHOICES:
            raise ValueError(f"axis order must be one of {AXIS_CHOICES}")
        if self.in_view not in IN_VIEW_MODES:
            raise ValueError(f"in-view mode must be one of {IN_VIEW_MODES}")
        if self.embodiedocc is not None:
            self.embodiedocc = Path(self.embodiedocc)


def _get(d: dict, key: str, path: Path):
    if key not in d:
        have = ", ".join(sorted(str(k) for k in d.keys()))
        raise ImportDataError(f"{path}: missing key '{key}' (keys present: {have})")
    return d[key]


def _float_array(v, key: str, path: Path) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise ImportDataError(f"{path}: '{key}' is not numeric ({type(v).__name__})") from None
    return a


def _labels(v, key: str, axis_order: str, path: Path) -> np.ndarray:
    a = np.asarray(v)
    if a.shape != C.GRID_DIMS:
        raise ImportDataError(
            f"{path}: '{key}' has shape {a.shape}, expected {C.GRID_DIMS} (60x60x36 labels)"
        )
    if a.dtype.kind == "f":
        if not np.isfinite(a).all() or not (a == np.round(a)).all():
            raise ImportDataError(f"{path}: '{key}' holds non-integer label values")
    elif a.dtype.kind not in "iub":
        raise ImportDataError(f"{path}: '{key}' has dtype {a.dtype}, expected integer labels")
    flat = a.reshape(-1)
    valid = ((flat >= 0) & (flat < C.NUM_CLASSES)) | (flat == C.UNKNOWN)
    if not valid.all():
        i = int(np.argmax(~valid))
        bad = flat[i]
        bad = int(bad) if a.dtype.kind != "f" else float(bad)
        raise ImportDataError(
            f"{path}: '{key}' has label {bad} at stored index {np.unravel_index(i, a.shape)}; "
            "labels must be 0..11 or 255"
        )
    a = a.astype(np.uint8)
    if axis_order not in AXIS_ORDERS:  # 'auto' is resolved per import, never per frame
        raise ValueError(f"axis order {axis_order!r} is not resolved to one of {AXIS_ORDERS}")
    if axis_order == "yxz":
        a = a.transpose(1, 0, 2)
    return np.ascontiguousarray(a)


def _intrinsics(v, path: Path, opts: ImportOptions) -> Intrinsics:
    k = _float_array(v, "intrinsic", path)
    if k.shape not in ((3, 3), (4, 4)):
        raise ImportDataError(f"{path}: 'intrinsic' has shape {k.shape}, expected 3x3 or 4x4")
    k = k[:3, :3]
    fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    if not np.isfinite(k).all() or not (fx > 0) or not (fy > 0):
        raise ImportDataError(f"{path}: 'intrinsic' is not a valid camera matrix: {k.tolist()}")
    sx = opts.target_size[0] / opts.source_size[0]
    sy = opts.target_size[1] / opts.source_size[1]
    return Intrinsics(fx * sx, fy * sy, cx * sx, cy * sy, opts.target_size[0], opts.target_size[1])


def frustum_mask(
    cam_to_world: np.ndarray,
    grid_to_world: np.ndarray,
    k: Intrinsics,
    dims=C.GRID_DIMS,
    voxel_size: float = C.VOXEL_SIZE,
) -> np.ndarray:
    """bool (dx, dy, dz): voxel centres in front of the camera (z > 0) that project inside the
    image, i.e. -0.5 <= u < width - 0.5 and -0.5 <= v < height - 0.5 (pixel centres at integer
    coordinates). Computed in float64."""
    ii, jj, kk = np.meshgrid(*(np.arange(d, dtype=np.float64) for d in dims), indexing="ij")
    pts = np.stack([(ii + 0.5) * voxel_size, (jj + 0.5) * voxel_size, (kk + 0.5) * voxel_size])
    pts = pts.reshape(3, -1)
    g2w = np.asarray(grid_to_world, dtype=np.float64)
    c2w = np.asarray(cam_to_world, dtype=np.float64)
    world = g2w[:3, :3] @ pts + g2w[:3, 3:4]
    r, t = c2w[:3, :3], c2w[:3, 3:4]
    cam = r.T @ (world - t)
    z = cam[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = k.fx * cam[0] / z + k.cx
        v = k.fy * cam[1] / z + k.cy
    inside = (z > 0) & (u >= -0.5) & (u < k.width - 0.5) & (v >= -0.5) & (v < k.height - 0.5)
    return inside.reshape(dims)


def _embodiedocc_path(root: Path, split: str, scene: str, stem: str) -> Path:
    base = root / "streme_occ_new_package"
    cands = [base / d / f"{scene}_{stem}_new.pkl" for d in EMBODIEDOCC_DIRS[split]]
    for c in cands:
        if c.is_file():
            return c
    raise ImportDataError(
        f"{cands[0]}: missing EmbodiedOcc label file for {scene} frame {stem} "
        f"(also looked for {cands[1]})"
    )


def convert_frame(
    path: Path, index: int, opts: ImportOptions, override: Path | None = None
) -> Frame:
    """One gathered_data pickle (and its optional EmbodiedOcc label pickle) -> Frame."""
    d = restricted_load(path)
    if not isinstance(d, dict):
        raise ImportDataError(f"{path}: expected a dict of arrays, found {type(d).__name__}")
    pose = _float_array(_get(d, "cam_pose", path), "cam_pose", path)
    if pose.shape != (4, 4):
        raise ImportDataError(f"{path}: 'cam_pose' has shape {pose.shape}, expected 4x4")
    c2w = pose.astype(np.float32)
    problem = rigid_transform_problem(c2w)
    if problem:
        raise ImportDataError(f"{path}: 'cam_pose' is not a rigid transform: {problem}")
    intr = _intrinsics(_get(d, "intrinsic", path), path, opts)
    origin = _float_array(_get(d, "voxel_origin", path), "voxel_origin", path).reshape(-1)
    if origin.size != 3 or not np.isfinite(origin).all():
        raise ImportDataError(
            f"{path}: 'voxel_origin' must be 3 finite numbers, got {origin.tolist()[:6]}"
        )
    g2w = np.eye(4, dtype=np.float32)
    g2w[:3, 3] = origin.astype(np.float32)
    if override is None:
        labels = _labels(_get(d, "target_1_4", path), "target_1_4", opts.axis_order, path)
    else:
        e = restricted_load(override)
        if not isinstance(e, dict):
            raise ImportDataError(f"{override}: expected a dict, found {type(e).__name__}")
        labels = _labels(
            _get(e, "local_label", override), "local_label", opts.embodiedocc_axis_order, override
        )
    in_view = frustum_mask(c2w, g2w, intr) if opts.in_view == "frustum" else None
    return Frame(index, labels, c2w, g2w, intr, in_view)


def list_frames(scene_dir: Path) -> list[tuple[int, str, Path]]:
    """(number, stem, path) of the frame pickles in a gathered_data scene folder, sorted."""
    if not scene_dir.is_dir():
        raise ImportDataError(f"{scene_dir}: no such scene directory")
    found: dict[int, Path] = {}
    for p in scene_dir.iterdir():
        m = _FRAME_RE.match(p.name)
        if not m or not p.is_file():
            continue
        n = int(m.group(1))
        if n in found:
            raise ImportDataError(f"{p}: frame number {n} also given by {found[n]}")
        found[n] = p
    if not found:
        raise ImportDataError(f"{scene_dir}: no frame pickles (NNNNN.pkl)")
    return [(n, found[n].stem, found[n]) for n in sorted(found)]


def _source(opts: ImportOptions) -> str:
    labels = (
        f"EmbodiedOcc-ScanNet local_label (axis order {opts.embodiedocc_axis_order})"
        if opts.embodiedocc
        else f"target_1_4 (axis order {opts.axis_order}{'; ' + opts.axis_note if opts.axis_note else ''})"
    )
    return (
        f"occwm.importers.occ_scannet: Occ-ScanNet gathered_data; labels {labels}; intrinsics "
        f"rescaled {opts.source_size[0]}x{opts.source_size[1]} -> "
        f"{opts.target_size[0]}x{opts.target_size[1]}; in_view {opts.in_view}"
    )


def convert_scene(root: Path, scene: str, split: str, opts: ImportOptions) -> Sequence:
    scene_dir = Path(root) / "gathered_data" / scene
    opts = resolve_axis_orders(root, {split: [scene]}, opts)
    seq = Sequence(scene_id=scene, split=split, source=_source(opts))
    for n, stem, path in list_frames(scene_dir):
        override = None
        if opts.embodiedocc is not None:
            override = _embodiedocc_path(opts.embodiedocc, split, scene, stem)
        seq.frames.append(convert_frame(path, n, opts, override))
    return seq


def read_scene_list(path) -> list[str]:
    p = Path(path)
    try:
        lines = p.read_text().splitlines()
    except OSError as e:
        raise ImportDataError(f"{p}: cannot read scene list ({e.strerror or e})") from None
    out, seen = [], set()
    for no, line in enumerate(lines, 1):
        s = line.split("#", 1)[0].strip()
        if not s:
            continue
        if not _SCENE_RE.match(s) or s in (".", ".."):
            raise ImportDataError(f"{p}:{no}: '{s}' is not a scene name")
        if s in seen:
            raise ImportDataError(f"{p}:{no}: scene {s} listed twice")
        seen.add(s)
        out.append(s)
    return out


def import_dataset(
    root,
    scenes: dict[str, list[str]],
    out,
    opts: ImportOptions | None = None,
    log=None,
    keep_going: bool = False,
) -> list[Path]:
    """Converts each split's scenes to OUT/<split>/<scene>.occseq; returns the written files.
    Each file is written atomically after its whole scene converted. Stops at the first error
    (raised), unless keep_going, in which case all errors are raised together at the end."""
    opts = opts or ImportOptions()
    root, out = Path(root), Path(out)
    if not (root / "gathered_data").is_dir():
        raise ImportDataError(f"{root / 'gathered_data'}: no such directory (is --root right?)")
    both = set(scenes.get("train", [])) & set(scenes.get("val", []))
    if both:
        raise ImportDataError(f"scenes in both train and val lists: {', '.join(sorted(both))}")
    opts = resolve_axis_orders(root, scenes, opts, log)
    written, errors = [], []
    for split, names in scenes.items():
        for scene in names:
            try:
                seq = convert_scene(root, scene, split, opts)
                target = out / split / f"{scene}.occseq"
                target.parent.mkdir(parents=True, exist_ok=True)
                write_sequence(target, seq, opts.zstd_level)
            except (ImportDataError, FormatError) as e:
                if not keep_going:
                    raise
                errors.append(str(e))
                if log:
                    log(f"error: {e}")
                continue
            written.append(target)
            if log:
                log(f"{target}: {len(seq.frames)} frames")
    if errors:
        raise ImportDataError(f"{len(errors)} scene(s) failed:\n" + "\n".join(errors))
    return written


def pose_warp_iou(prev: Frame, nxt: Frame, voxel_size: float = C.VOXEL_SIZE) -> tuple[int, int]:
    """Occupancy agreement of two consecutive frames: prev's labels warped into nxt's grid by
    their grid poses (nearest voxel), against nxt's labels, over the voxels known in both.
    Returns (intersection, union) counts of the occupied (class 1..11) voxels."""
    dims = nxt.labels.shape
    ii, jj, kk = np.meshgrid(*(np.arange(d, dtype=np.float64) for d in dims), indexing="ij")
    pts = np.stack([ii.ravel(), jj.ravel(), kk.ravel()]) * voxel_size + voxel_size / 2
    g1 = np.asarray(nxt.grid_to_world, np.float64)
    g0 = np.asarray(prev.grid_to_world, np.float64)
    m = np.linalg.inv(g0) @ g1
    q = np.floor((m[:3, :3] @ pts + m[:3, 3:4]) / voxel_size).astype(np.int64)
    inside = np.all((q >= 0) & (q < np.array(dims)[:, None]), axis=0)
    warped = np.full(q.shape[1], C.UNKNOWN, np.uint8)
    warped[inside] = prev.labels[q[0, inside], q[1, inside], q[2, inside]]
    b = nxt.labels.ravel()
    known = (warped != C.UNKNOWN) & (b != C.UNKNOWN)
    occ_a = known & (warped >= 1) & (warped < C.NUM_CLASSES)
    occ_b = known & (b >= 1) & (b < C.NUM_CLASSES)
    return int((occ_a & occ_b).sum()), int((occ_a | occ_b).sum())


def axis_order_consistency(root, scene: str, opts: ImportOptions | None = None,
                           pairs: int = AUTO_PAIRS, split: str = "train") -> dict:
    """Cross-frame evidence for the label axis order of a scene: pose-warp IoU (percent) of each
    of the first `pairs` consecutive frame pairs whose grids moved, with the labels read as xyz
    and as yxz. The right reading makes consecutive frames agree; the wrong one scrambles the
    shift between them. Labels come from target_1_4, or from EmbodiedOcc's local_label when
    opts.embodiedocc is set."""
    opts = opts or ImportOptions(axis_order="xyz")
    frames = list_frames(Path(root) / "gathered_data" / scene)
    counts = {o: [0, 0] for o in AXIS_ORDERS}
    used = 0
    prev = None
    for n, stem, path in frames:
        if used >= pairs:
            break
        override = (_embodiedocc_path(opts.embodiedocc, split, scene, stem)
                    if opts.embodiedocc is not None else None)
        cur = {o: convert_frame(path, n, ImportOptions(axis_order=o, embodiedocc=opts.embodiedocc,
                                                       embodiedocc_axis_order=o, in_view="none"),
                                override) for o in AXIS_ORDERS}
        if prev is not None:
            shift = np.abs(cur["xyz"].grid_to_world[:3, 3] - prev["xyz"].grid_to_world[:3, 3]).max()
            if shift >= C.VOXEL_SIZE / 2:  # a pair that did not move tells the readings apart not at all
                for o in AXIS_ORDERS:
                    i, u = pose_warp_iou(prev[o], cur[o])
                    counts[o][0] += i
                    counts[o][1] += u
                used += 1
        prev = cur
    iou = {o: (100.0 * c[0] / c[1] if c[1] else float("nan")) for o, c in counts.items()}
    return {"scene": scene, "pairs": used, "iou": iou}


def decide_axis_order(evidence: dict, what: str) -> str:
    """The order the evidence supports, or ImportDataError when it cannot tell."""
    iou, pairs = evidence["iou"], evidence["pairs"]
    shown = f"xyz {iou['xyz']:.1f} vs yxz {iou['yxz']:.1f}"
    if pairs == 0:
        raise ImportDataError(
            f"{what}: cannot decide the axis order from scene {evidence['scene']}: no two "
            "consecutive frames whose grids moved; pass --axis-order xyz or yxz")
    best = max(AXIS_ORDERS, key=lambda o: -1.0 if np.isnan(iou[o]) else iou[o])
    other = "yxz" if best == "xyz" else "xyz"
    if np.isnan(iou[best]) or not iou[best] - (0.0 if np.isnan(iou[other]) else iou[other]) >= AUTO_MARGIN:
        raise ImportDataError(
            f"{what}: cannot decide the axis order from scene {evidence['scene']}: pose-warp IoU "
            f"between consecutive frames {shown} over {pairs} pair(s), less than {AUTO_MARGIN:.0f} "
            "points apart; pass --axis-order xyz or yxz")
    return best


def resolve_axis_orders(root, scenes: dict[str, list[str]], opts: ImportOptions, log=None) -> ImportOptions:
    """opts with 'auto' replaced by the order decided on the first listed scene."""
    if "auto" not in (opts.axis_order, opts.embodiedocc_axis_order):
        return opts
    first = next(((split, s) for split, names in scenes.items() for s in names), None)
    if first is None:
        return opts
    split, scene = first
    out = ImportOptions(**{**opts.__dict__})
    if opts.axis_order == "auto":
        ev = axis_order_consistency(root, scene, ImportOptions(axis_order="xyz"), split=split)
        out.axis_order = decide_axis_order(ev, "target_1_4")
        out.axis_note = (f"auto: pose-warp IoU of consecutive frames xyz {ev['iou']['xyz']:.1f} vs "
                         f"yxz {ev['iou']['yxz']:.1f} on {scene}")
        if log:
            log(f"axis order of target_1_4: {out.axis_order} (pose-warp IoU between consecutive "
                f"frames of {scene}: xyz {ev['iou']['xyz']:.1f}, yxz {ev['iou']['yxz']:.1f})")
    if opts.embodiedocc is not None and opts.embodiedocc_axis_order == "auto":
        ev = axis_order_consistency(root, scene, ImportOptions(axis_order="xyz", embodiedocc=opts.embodiedocc),
                                    split=split)
        out.embodiedocc_axis_order = decide_axis_order(ev, "local_label")
        if log:
            log(f"axis order of local_label: {out.embodiedocc_axis_order} (xyz {ev['iou']['xyz']:.1f}, "
                f"yxz {ev['iou']['yxz']:.1f})")
    elif opts.embodiedocc_axis_order == "auto":
        out.embodiedocc_axis_order = out.axis_order
    return out


def axis_order_evidence(root, scene: str, frames: int = 5) -> dict[str, float]:
    """Diagnostic: for the first frames of a scene, the fraction of occupied voxels that lie in
    the camera frustum when target_1_4 is read as xyz and as yxz. Surfaces a camera sees lie in
    its frustum, so the right order usually scores clearly higher (a heuristic, not a proof)."""
    inside = {o: 0 for o in AXIS_ORDERS}
    total = {o: 0 for o in AXIS_ORDERS}
    for n, _, path in list_frames(Path(root) / "gathered_data" / scene)[:frames]:
        for order in AXIS_ORDERS:
            f = convert_frame(path, n, ImportOptions(axis_order=order))
            occ = (f.labels >= 1) & (f.labels < C.NUM_CLASSES)
            inside[order] += int((occ & f.in_view).sum())
            total[order] += int(occ.sum())
    return {o: (inside[o] / total[o] if total[o] else float("nan")) for o in AXIS_ORDERS}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python3 -m occwm.importers.occ_scannet",
        description="Convert Occ-ScanNet (optionally with EmbodiedOcc-ScanNet labels) to "
        ".occseq files. Loads pickles: use on trusted local data only.",
    )
    ap.add_argument("--root", required=True, type=Path, help="Occ-ScanNet root (has gathered_data/)")
    ap.add_argument("--scenes-train", type=Path, help="text file, one train scene per line")
    ap.add_argument("--scenes-val", type=Path, help="text file, one val scene per line")
    ap.add_argument("--out", type=Path, help="output directory (gets train/ and val/)")
    ap.add_argument(
        "--axis-order",
        choices=AXIS_CHOICES,
        default=DEFAULT_AXIS_ORDER,
        help="index order of the stored label arrays: xyz = [x][y][z], yxz = [y][x][z] "
        "(transposed on import), or auto (default): the reading under which consecutive frames "
        "of the first scene agree under pose-warp, refused when the evidence is ambiguous",
    )
    ap.add_argument("--embodiedocc", type=Path, help="EmbodiedOcc-ScanNet root: take labels "
                    "from streme_occ_new_package/{train|test}/<scene>_<NNNNN>_new.pkl")
    ap.add_argument("--embodiedocc-axis-order", choices=AXIS_CHOICES,
                    help="axis order of local_label (default: --axis-order)")
    ap.add_argument("--in-view", choices=IN_VIEW_MODES, default="frustum",
                    help="store an in-view mask computed from the camera frustum (default) or none")
    ap.add_argument("--zstd-level", type=int, default=9)
    ap.add_argument("--keep-going", action="store_true",
                    help="convert the other scenes after an error; fail at the end")
    ap.add_argument("--report-axis-order", metavar="SCENE",
                    help="print the frustum evidence for both axis orders on SCENE and exit")
    args = ap.parse_args(argv)
    try:
        if args.report_axis_order:
            ev = axis_order_evidence(args.root, args.report_axis_order)
            cons = axis_order_consistency(args.root, args.report_axis_order)
            for order, v in ev.items():
                print(f"{order}: pose-warp IoU between consecutive frames {cons['iou'][order]:.1f} "
                      f"({cons['pairs']} pairs); {100 * v:.1f}% of occupied voxels inside the camera "
                      "frustum")
            try:
                print(f"auto would choose: {decide_axis_order(cons, 'target_1_4')}")
            except ImportDataError as e:
                print(f"auto would refuse: {e}")
            return 0
        if args.out is None or (args.scenes_train is None and args.scenes_val is None):
            ap.error("--out and at least one of --scenes-train / --scenes-val are required")
        scenes = {}
        if args.scenes_train is not None:
            scenes["train"] = read_scene_list(args.scenes_train)
        if args.scenes_val is not None:
            scenes["val"] = read_scene_list(args.scenes_val)
        opts = ImportOptions(
            axis_order=args.axis_order,
            embodiedocc=args.embodiedocc,
            embodiedocc_axis_order=args.embodiedocc_axis_order,
            in_view=args.in_view,
            zstd_level=args.zstd_level,
        )
        files = import_dataset(
            args.root,
            scenes,
            args.out,
            opts,
            log=lambda m: print(m, file=sys.stderr),
            keep_going=args.keep_going,
        )
    except (ImportDataError, FormatError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(f"wrote {len(files)} sequence files under {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
