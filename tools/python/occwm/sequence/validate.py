"""Checks shared by the reader and the writer, in the C++ reader's order (validate_sequence in
runtime/src/format/sequence/io.cpp)."""
from __future__ import annotations

import numpy as np

from occwm import classes as _cls
from .model import (
    FormatError,
    Frame,
    GridSpec,
    Intrinsics,
    MAX_DIM,
    MAX_FRAMES,
    MAX_VOXELS,
    Sequence,
    class_count,
)

def rigid_transform_problem(m, tol: float = 1e-3) -> str:
    """Empty string when m (16 values, row-major, float32) is a finite rigid transform;
    otherwise the first problem found, worded as in runtime/src/support/geometry.cpp."""
    flat = np.asarray(m, dtype=np.float32).reshape(-1)
    if flat.size != 16:
        return f"has {flat.size} values, expected 16"
    finite = np.isfinite(flat)
    if not finite.all():
        return f"element {int(np.argmin(finite))} is not finite"
    if flat[12] != 0 or flat[13] != 0 or flat[14] != 0 or flat[15] != 1:
        return "last row is not 0 0 0 1"
    r = flat.reshape(4, 4)[:3, :3].astype(np.float64)
    ortho = float(np.abs(r.T @ r - np.eye(3)).max())
    if ortho > tol:
        return f"rotation is not orthonormal (max |R^T R - I| = {ortho:g})"
    det = float(
        r[0, 0] * (r[1, 1] * r[2, 2] - r[2, 1] * r[1, 2])
        - r[1, 0] * (r[0, 1] * r[2, 2] - r[2, 1] * r[0, 2])
        + r[2, 0] * (r[0, 1] * r[1, 2] - r[1, 1] * r[0, 2])
    )
    if abs(det - 1.0) > tol:
        return f"rotation determinant is {det:g}, not +1"
    return ""


def _check_grid(g: GridSpec, name: str) -> None:
    if len(g.dims) != 3:
        raise FormatError(f"{name}: grid spec must have 3 dimensions")
    for d in g.dims:
        if d < 1 or d > MAX_DIM:
            raise FormatError(f"{name}: grid dimension {d} outside 1..{MAX_DIM}")
    if g.voxel_count > MAX_VOXELS:
        raise FormatError(f"{name}: grid has too many voxels")
    vs = np.float32(g.voxel_size)
    if not (vs > 0.0) or not (vs < 100.0):
        raise FormatError(f"{name}: voxel size {float(vs):f} is not a positive length")


def _check_frame(f: Frame, g: GridSpec, i: int, name: str, classes: int = _cls.NUM_CLASSES) -> None:
    ctx = f"{name}: frame {i}"
    if not isinstance(f, Frame):
        raise FormatError(f"{ctx}: is a {type(f).__name__}, not an occwm.sequence.Frame")
    if not 0 <= f.index <= 0xFFFFFFFF:
        raise FormatError(f"{ctx}: index {f.index} does not fit in 32 bits")
    labels = np.asarray(f.labels)
    n = g.voxel_count
    if labels.size != n:
        raise FormatError(f"{ctx}: labels have {labels.size} voxels, grid needs {n}")
    if labels.dtype != np.uint8:
        raise FormatError(f"{ctx}: labels must be uint8, not {labels.dtype}")
    if labels.shape != tuple(g.dims) and labels.ndim != 1:
        raise FormatError(f"{ctx}: labels have shape {labels.shape}, grid is {tuple(g.dims)}")
    flat = labels.reshape(-1)
    bad = _cls.first_invalid_label(flat, classes)
    if bad is not None:
        raise FormatError(
            f"{ctx}: label {int(flat[bad])} at voxel {bad} is not 0..{classes - 1} or 255"
        )
    if f.in_view is not None:
        iv = np.asarray(f.in_view)
        if iv.size != n:
            raise FormatError(f"{ctx}: in-view mask has {iv.size} voxels, grid needs {n}")
        if iv.shape != tuple(g.dims) and iv.ndim != 1:
            raise FormatError(f"{ctx}: in-view mask has shape {iv.shape}, grid is {tuple(g.dims)}")
    if f.observed is not None:
        obs = np.asarray(f.observed)
        if obs.size != n:
            raise FormatError(f"{ctx}: observed labels have {obs.size} voxels, grid needs {n}")
        if obs.dtype != np.uint8:
            raise FormatError(f"{ctx}: observed labels must be uint8, not {obs.dtype}")
        if obs.shape != tuple(g.dims) and obs.ndim != 1:
            raise FormatError(
                f"{ctx}: observed labels have shape {obs.shape}, grid is {tuple(g.dims)}"
            )
        oflat = obs.reshape(-1)
        bad = _cls.first_invalid_label(oflat, classes)
        if bad is not None:
            raise FormatError(
                f"{ctx}: observed label {int(oflat[bad])} at voxel {bad} is not "
                f"0..{classes - 1} or 255"
            )
    if (f.observed_cam_to_world is None) != (f.observed_grid_to_world is None):
        raise FormatError(
            f"{ctx}: an observed pose needs both observed_cam_to_world and observed_grid_to_world"
        )
    if f.observed_cam_to_world is not None:
        for what, m in (
            ("observed_cam_to_world", f.observed_cam_to_world),
            ("observed_grid_to_world", f.observed_grid_to_world),
        ):
            if np.asarray(m).size != 16:
                raise FormatError(f"{ctx}: {what} has {np.asarray(m).size} values, expected 16")
            p = rigid_transform_problem(m)
            if p:
                raise FormatError(f"{ctx}: {what} is not a rigid transform: {p}")
    t = f.time
    if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)):
        raise FormatError(f"{ctx}: time must be a number of seconds, not a {type(t).__name__}")
    t = float(t)
    if not (t == -1.0 or (np.isfinite(t) and t >= 0.0)):
        raise FormatError(f"{ctx}: time {t:f} s is neither -1 (not recorded) nor a finite time >= 0")
    for what, m in (("cam_to_world", f.cam_to_world), ("grid_to_world", f.grid_to_world)):
        if np.asarray(m).size != 16:
            raise FormatError(f"{ctx}: {what} has {np.asarray(m).size} values, expected 16")
        p = rigid_transform_problem(m)
        if p:
            raise FormatError(f"{ctx}: {what} is not a rigid transform: {p}")
    k = f.intrinsics
    if not isinstance(k, Intrinsics):
        raise FormatError(f"{ctx}: intrinsics must be an occwm.sequence.Intrinsics")
    vals = np.array([k.fx, k.fy, k.cx, k.cy], dtype=np.float32)
    if (
        not np.isfinite(vals).all()
        or not (vals[0] > 0)
        or not (vals[1] > 0)
        or k.width <= 0
        or k.height <= 0
        or k.width > 100000
        or k.height > 100000
    ):
        raise FormatError(f"{ctx}: intrinsics are not a valid pinhole camera")


def validate_sequence(seq: Sequence, name: str = "<memory>") -> None:
    """Checks an in-memory sequence the way the reader checks a file; raises FormatError."""
    _check_grid(seq.grid, name)
    if len(seq.frames) > MAX_FRAMES:
        raise FormatError(f"{name}: too many frames")
    ids = set()
    for c in seq.classes:
        if c.id in ids:
            raise FormatError(f"{name}: class id {c.id} repeated")
        ids.add(c.id)
        if not 0 <= c.id <= 255 or len(c.rgb) != 3 or not all(0 <= v <= 255 for v in c.rgb):
            raise FormatError(f"{name}: class table entry {c.id} has an id or colour out of range")
        if c.id >= _cls.MAX_CLASSES:
            raise FormatError(
                f"{name}: class id {c.id} beyond the {_cls.MAX_CLASSES} classes readers support"
            )
        if not isinstance(c.name, str):
            raise FormatError(f"{name}: class table entry {c.id} lacks a name or colour")
    for text, what in ((seq.scene_id, "scene_id"), (seq.split, "split"), (seq.source, "source")):
        if not isinstance(text, str):
            raise FormatError(f"{name}: {what} must be a str")
    classes = class_count(seq)
    for i, f in enumerate(seq.frames):
        _check_frame(f, seq.grid, i, name, classes)
