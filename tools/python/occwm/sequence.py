"""Reader and writer for occwm sequence files (.occseq), matching runtime/src/sequence_io.cpp.

A sequence file holds one scene's sequence of local semantic occupancy grids with camera and
grid poses (schema/occseq.fbs, docs/sequence-format.md). This module reads and writes them with
numpy:

    seq = read_sequence("scene0000_00.occseq")
    seq.frames[0].labels          # uint8 (60, 60, 36), [i, j, k], k = height
    write_sequence("copy.occseq", seq)

Reading applies the same checks as the C++ reader, in the same order: file identifier, a
structural verification equivalent to the FlatBuffers verifier, supported version (a newer major
version is refused), grid spec, the class table (unique ids below MAX_CLASSES), per-frame sizes,
label range (0..C-1 or 255 with C = class_count(seq), also for the observation channel of format
1.2), finite rigid transforms (observed poses in pairs), the frame time (format 1.2: -1 or a
finite time >= 0) and a valid pinhole camera. Any failure raises FormatError naming the file and the
problem. The encoder lays the buffer out exactly as the C++ writer does (same FlatBuffers
layout, same zstd level and library), so both produce the same bytes for the same content.
Writing is atomic: a temporary file in the target directory renamed over the target.
"""
from __future__ import annotations

import struct
import warnings
import zlib

from dataclasses import dataclass, field
from pathlib import Path

import flatbuffers
import numpy as np
import zstandard

from occwm import classes as _cls
from occwm.fileio import write_bytes_atomic
from occwm.fbs import ClassInfo as _fb_class
from occwm.fbs import Frame as _fb_frame
from occwm.fbs import GridSpec as _fb_grid
from occwm.fbs import Intrinsics as _fb_intr
from occwm.fbs import Sequence as _fb_seq
from occwm.fbs import VoxelBlob as _fb_blob
from occwm.fbs.Compression import Compression as _Compression

__all__ = [
    "VERSION_MAJOR",
    "VERSION_MINOR",
    "VERSION_MINOR_NO_OBSERVATION",
    "EXTENSION",
    "FILE_IDENTIFIER",
    "FormatError",
    "Intrinsics",
    "GridSpec",
    "ClassInfo",
    "Frame",
    "Sequence",
    "observed_labels",
    "observed_cam_to_world",
    "observed_grid_to_world",
    "has_observation",
    "uses_format_1_2",
    "default_classes",
    "classes_with_person",
    "class_count",
    "encode_sequence",
    "decode_sequence",
    "read_sequence",
    "write_sequence",
    "validate_sequence",
    "list_sequence_files",
    "rigid_transform_problem",
    "pack_bits",
    "unpack_bits",
    "verify_buffer",
    "read_sequences",
    "write_bytes_atomic",
    "DEFAULT_ZSTD_LEVEL",
]

VERSION_MAJOR = 1
# 1.1: the checksum trailer; 1.2: the observation channel (Frame.observed*) and frame times
# (Frame.time). Writers store 1.1 when no frame uses either, so ground-truth-only files keep their
# 1.1 bytes (as kSequenceVersionMinor / kSequenceVersionMinorNoObservation in occwm/sequence.h).
VERSION_MINOR = 2
VERSION_MINOR_NO_OBSERVATION = 1
TRAILER_MAGIC = b"OCSQCRC1"
TRAILER_SIZE = 16
EXTENSION = ".occseq"
FILE_IDENTIFIER = b"OCSQ"
DEFAULT_ZSTD_LEVEL = 9  # same as the C++ WriteOptions default

# Bounds that keep a hostile file from asking for absurd allocations (as in sequence_io.cpp).
MAX_DIM = 1024
MAX_VOXELS = 1 << 26
MAX_FRAMES = 100000


class FormatError(ValueError):
    """A file or buffer was refused: truncated, corrupt, wrong identifier, unsupported version
    or semantically invalid. The message starts with the file name (or "<memory>")."""


# ---------------------------------------------------------------------------------------------
# In-memory model


def _f32(v) -> float:
    return float(np.float32(v))


@dataclass
class Intrinsics:
    """Pinhole camera of a frame (pixels). Floats are held at float32 precision, as stored."""

    fx: float = 577.0
    fy: float = 577.0
    cx: float = 319.5
    cy: float = 239.5
    width: int = 640
    height: int = 480

    def __post_init__(self):
        self.fx, self.fy, self.cx, self.cy = (_f32(v) for v in (self.fx, self.fy, self.cx, self.cy))
        self.width, self.height = int(self.width), int(self.height)

    def matrix(self) -> np.ndarray:
        """3x3 K (float64)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass
class GridSpec:
    dims: tuple[int, int, int] = _cls.GRID_DIMS
    voxel_size: float = _cls.VOXEL_SIZE

    def __post_init__(self):
        self.dims = tuple(int(d) for d in self.dims)
        self.voxel_size = _f32(self.voxel_size)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.dims

    @property
    def voxel_count(self) -> int:
        n = 1
        for d in self.dims:
            n *= d
        return n


@dataclass
class ClassInfo:
    id: int
    name: str
    rgb: tuple[int, int, int]

    def __post_init__(self):
        self.id = int(self.id)
        self.rgb = tuple(int(v) for v in self.rgb)


def default_classes() -> list[ClassInfo]:
    return [ClassInfo(c.id, c.name, c.rgb) for c in _cls.CLASS_TABLE]


def classes_with_person() -> list[ClassInfo]:
    """The standard table with person (12) appended, the people track's table."""
    p = _cls.PERSON_CLASS
    return default_classes() + [ClassInfo(p.id, p.name, p.rgb)]


def class_count(seq_or_table) -> int:
    """The class count of a sequence's class table (or of a table): the largest class id + 1, the
    standard table's 12 when it is empty (occwm::class_count). Labels run 0..count-1 (or 255)."""
    table = seq_or_table.classes if isinstance(seq_or_table, Sequence) else seq_or_table
    return _cls.class_count(table)


def _identity() -> np.ndarray:
    return np.eye(4, dtype=np.float32)


@dataclass(eq=False)
class Frame:
    """One frame. labels: uint8 array of the grid's shape in [i, j, k] order (k = height), so
    that labels.ravel() follows the C++ flat index (i * dy + j) * dz + k. in_view: optional bool
    array of the same shape (True = inside this camera's view). Matrices: float32 (4, 4)
    row-major; cam_to_world uses OpenCV camera axes, grid_to_world maps grid metres to world.

    The observation channel (format 1.2), all optional: observed, a uint8 array like labels with
    what the robot's own perception gave; observed_cam_to_world / observed_grid_to_world, the
    poses it believed (float32 (4, 4), both or neither). None = the ground truth (see
    observed_labels() and friends). time (format 1.2): seconds since the scene's first frame,
    -1 = not recorded (stored as a double; written only when recorded)."""

    index: int
    labels: np.ndarray
    cam_to_world: np.ndarray = field(default_factory=_identity)
    grid_to_world: np.ndarray = field(default_factory=_identity)
    intrinsics: Intrinsics = field(default_factory=Intrinsics)
    in_view: np.ndarray | None = None
    observed: np.ndarray | None = None
    observed_cam_to_world: np.ndarray | None = None
    observed_grid_to_world: np.ndarray | None = None
    time: float = -1.0

    def __post_init__(self):
        self.index = int(self.index)
        if isinstance(self.time, (int, float, np.integer, np.floating)) and not isinstance(
            self.time, bool
        ):
            self.time = float(self.time)
        self.labels = np.asarray(self.labels)
        self.cam_to_world = np.asarray(self.cam_to_world, dtype=np.float32)
        self.grid_to_world = np.asarray(self.grid_to_world, dtype=np.float32)
        if self.in_view is not None:
            self.in_view = np.asarray(self.in_view)
            if self.in_view.dtype != np.bool_:
                self.in_view = self.in_view != 0
        if self.observed is not None:
            self.observed = np.asarray(self.observed)
        if self.observed_cam_to_world is not None:
            self.observed_cam_to_world = np.asarray(self.observed_cam_to_world, dtype=np.float32)
        if self.observed_grid_to_world is not None:
            self.observed_grid_to_world = np.asarray(self.observed_grid_to_world, dtype=np.float32)

    def __eq__(self, other) -> bool:
        if not isinstance(other, Frame):
            return NotImplemented
        for a, b in (
            (self.in_view, other.in_view),
            (self.observed, other.observed),
            (self.observed_cam_to_world, other.observed_cam_to_world),
            (self.observed_grid_to_world, other.observed_grid_to_world),
        ):
            if (a is None) != (b is None):
                return False
        return (
            self.index == other.index
            and self.time == other.time
            and self.labels.dtype == other.labels.dtype
            and np.array_equal(self.labels, other.labels)
            and (self.in_view is None or np.array_equal(self.in_view, other.in_view))
            and np.array_equal(self.cam_to_world, other.cam_to_world)
            and np.array_equal(self.grid_to_world, other.grid_to_world)
            and self.intrinsics == other.intrinsics
            and (
                self.observed is None
                or (
                    self.observed.dtype == other.observed.dtype
                    and np.array_equal(self.observed, other.observed)
                )
            )
            and (
                self.observed_cam_to_world is None
                or np.array_equal(self.observed_cam_to_world, other.observed_cam_to_world)
            )
            and (
                self.observed_grid_to_world is None
                or np.array_equal(self.observed_grid_to_world, other.observed_grid_to_world)
            )
        )


def observed_labels(f: Frame) -> np.ndarray:
    """What a method is fed for a frame: the observed labels where the frame has them, else the
    ground truth (occwm::observed_labels)."""
    return f.labels if f.observed is None else f.observed


def observed_cam_to_world(f: Frame) -> np.ndarray:
    """The camera pose the robot believed, else the true one."""
    return f.cam_to_world if f.observed_cam_to_world is None else f.observed_cam_to_world


def observed_grid_to_world(f: Frame) -> np.ndarray:
    """The grid pose the robot believed, else the true one."""
    return f.grid_to_world if f.observed_grid_to_world is None else f.observed_grid_to_world


def has_observation(f: Frame) -> bool:
    """True when the frame carries any field of the observation channel (format 1.2)."""
    return (
        f.observed is not None
        or f.observed_cam_to_world is not None
        or f.observed_grid_to_world is not None
    )


def uses_format_1_2(f: Frame) -> bool:
    """True when a frame uses a field of format 1.2 (the observation channel or its time)."""
    return has_observation(f) or f.time != -1.0


@dataclass(eq=False)
class Sequence:
    """One scene's sequence. classes: the class table stored in the file; an empty list is
    written as the standard table (default_classes())."""

    scene_id: str = ""
    split: str = ""
    source: str = ""
    grid: GridSpec = field(default_factory=GridSpec)
    classes: list[ClassInfo] = field(default_factory=list)
    frames: list[Frame] = field(default_factory=list)

    def __eq__(self, other) -> bool:
        if not isinstance(other, Sequence):
            return NotImplemented
        return (
            self.scene_id == other.scene_id
            and self.split == other.split
            and self.source == other.source
            and self.grid == other.grid
            and self.classes == other.classes
            and len(self.frames) == len(other.frames)
            and all(a == b for a, b in zip(self.frames, other.frames))
        )

    def labels(self) -> np.ndarray:
        """All frames' labels stacked: uint8 (T, dx, dy, dz)."""
        if not self.frames:
            return np.zeros((0, *self.grid.dims), dtype=np.uint8)
        return np.stack([f.labels for f in self.frames])


# ---------------------------------------------------------------------------------------------
# Checks shared by the reader and the writer (validate_sequence in sequence_io.cpp)


def rigid_transform_problem(m, tol: float = 1e-3) -> str:
    """Empty string when m (16 values, row-major, float32) is a finite rigid transform;
    otherwise the first problem found, worded as in runtime/src/geometry.cpp."""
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


# ---------------------------------------------------------------------------------------------
# Bits and zstd (zstd_codec.cpp)


def pack_bits(values: np.ndarray) -> bytes:
    """1 bit per value, LSB first: value i is bit (i % 8) of byte i // 8; nonzero -> 1."""
    return np.packbits(np.asarray(values).reshape(-1) != 0, bitorder="little").tobytes()


def unpack_bits(bits, count: int) -> np.ndarray:
    """Inverse of pack_bits: a bool array of count values."""
    return np.unpackbits(np.frombuffer(bits, dtype=np.uint8), count=count, bitorder="little").astype(
        bool
    )


def _zstd_compress(raw: bytes, level: int) -> bytes:
    # Same library and level as the C++ writer; content size in the header, no checksum
    # (ZSTD_compress's defaults).
    return zstandard.ZstdCompressor(level=level).compress(raw)


_ZSTD_MAGIC = 0xFD2FB528
_ZSTD_SKIPPABLE_START = 0x184D2A50
_ZSTD_SKIPPABLE_MASK = 0xFFFFFFF0
_ZSTD_STARTING_INPUT = 5  # ZSTD_startingInputLength for the zstd1 format


def _zstd_frame_size(data: bytes, pos: int, what: str) -> int:
    """Compressed size of the zstd frame starting at pos (ZSTD_findFrameCompressedSize)."""
    view = data[pos:]
    if struct.unpack_from("<I", view, 0)[0] != _ZSTD_MAGIC:
        raise FormatError(f"{what}: corrupt zstd data (Unknown frame descriptor)")
    try:
        params = zstandard.get_frame_parameters(view)
        at = zstandard.frame_header_size(view)
    except zstandard.ZstdError:
        raise FormatError(f"{what}: corrupt zstd data (Src size is incorrect)") from None
    while True:
        if len(view) - at < 3:
            raise FormatError(f"{what}: corrupt zstd data (Src size is incorrect)")
        header = view[at] | (view[at + 1] << 8) | (view[at + 2] << 16)
        last, block_type, block_size = header & 1, (header >> 1) & 3, header >> 3
        if block_type == 3:
            raise FormatError(f"{what}: corrupt zstd data (Data corruption detected)")
        at += 3 + (1 if block_type == 1 else block_size)
        if at > len(view):
            raise FormatError(f"{what}: corrupt zstd data (Src size is incorrect)")
        if last:
            break
    if params.has_checksum:
        at += 4
        if at > len(view):
            raise FormatError(f"{what}: corrupt zstd data (Src size is incorrect)")
    return at


def _zstd_decompress(data: bytes, raw_size: int, what: str) -> bytes:
    """Decodes a zstd blob with the semantics of ZSTD_decompress into a raw_size buffer (as in
    zstd_codec.cpp): the first frame's declared size must match, every frame in the blob is
    decoded (skippable frames skipped), the input must be consumed entirely and the output
    must be exactly raw_size bytes. Output is never allowed to grow past raw_size + 1 bytes."""
    try:
        declared = zstandard.frame_content_size(data)
    except zstandard.ZstdError:
        raise FormatError(f"{what}: not a zstd frame") from None
    if declared != -1 and declared != raw_size:
        raise FormatError(f"{what}: zstd frame declares {declared} bytes, expected {raw_size}")
    chunks = []
    got = 0
    pos = 0
    dctx = zstandard.ZstdDecompressor()
    while len(data) - pos >= _ZSTD_STARTING_INPUT:
        magic = struct.unpack_from("<I", data, pos)[0]
        if (magic & _ZSTD_SKIPPABLE_MASK) == _ZSTD_SKIPPABLE_START:
            if len(data) - pos < 8:
                raise FormatError(f"{what}: corrupt zstd data (Src size is incorrect)")
            size = 8 + struct.unpack_from("<I", data, pos + 4)[0]
            if size > len(data) - pos:
                raise FormatError(f"{what}: corrupt zstd data (Src size is incorrect)")
            pos += size
            continue
        size = _zstd_frame_size(data, pos, what)
        frame = data[pos : pos + size]
        pos += size
        try:
            with dctx.stream_reader(frame) as r:
                while got <= raw_size:
                    chunk = r.read(raw_size + 1 - got)
                    if not chunk:
                        break
                    chunks.append(chunk)
                    got += len(chunk)
        except zstandard.ZstdError as e:
            msg = str(e).replace("zstd decompress error: ", "")
            raise FormatError(f"{what}: corrupt zstd data ({msg})") from None
        if got > raw_size:
            raise FormatError(f"{what}: corrupt zstd data (Destination buffer is too small)")
    if pos != len(data):
        raise FormatError(f"{what}: corrupt zstd data (Src size is incorrect)")
    if got != raw_size:
        raise FormatError(f"{what}: decoded {got} bytes, expected {raw_size}")
    return b"".join(chunks)


# ---------------------------------------------------------------------------------------------
# Structural verification, equivalent to flatbuffers::Verifier (2.0.x) run on this schema.
# Python's flatbuffers package has no verifier; without one a corrupt file would surface as an
# IndexError or struct.error deep in the accessors, or as garbage.

_MAX_BUFFER_SIZE = (1 << 31) - 1  # FLATBUFFERS_MAX_BUFFER_SIZE
_MIN_BUFFER_SIZE = 12  # FLATBUFFERS_MIN_BUFFER_SIZE
_MAX_DEPTH = 64
_MAX_TABLES = 1000000


class _Verifier:
    def __init__(self, buf: bytes):
        self.buf = buf
        self.size = len(buf)
        self.depth = 0
        self.tables = 0

    # Verifier::Verify(elem, elem_len)
    def _in(self, elem: int, length: int) -> bool:
        return length < self.size and 0 <= elem <= self.size - length

    # Verifier::Verify<T>(elem): aligned and in bounds
    def _scalar(self, elem: int, width: int) -> bool:
        return elem % width == 0 and self._in(elem, width)

    def _u16(self, pos: int) -> int:
        return struct.unpack_from("<H", self.buf, pos)[0]

    def _u32(self, pos: int) -> int:
        return struct.unpack_from("<I", self.buf, pos)[0]

    def _i32(self, pos: int) -> int:
        return struct.unpack_from("<i", self.buf, pos)[0]

    # Verifier::VerifyOffset(start): the position the offset points at, or None
    def _offset(self, start: int):
        if not self._scalar(start, 4):
            return None
        o = self._u32(start)
        if o == 0 or o >= 1 << 31:
            return None
        if not self._in(start + o, 1):
            return None
        return start + o

    # Verifier::VerifyTableStart: the vtable position, or None
    def _table_start(self, t: int):
        if not self._scalar(t, 4):
            return None
        vt = t - self._i32(t)
        self.depth += 1
        self.tables += 1
        if self.depth > _MAX_DEPTH or self.tables > _MAX_TABLES:
            return None
        if not self._scalar(vt, 2):
            return None
        vsize = self._u16(vt)
        if vsize % 2 != 0 or not self._in(vt, vsize):
            return None
        return vt

    def _end_table(self) -> bool:
        self.depth -= 1
        return True

    # Table::GetOptionalFieldOffset
    def _field(self, vt: int, field_off: int) -> int:
        vsize = self._u16(vt)
        return self._u16(vt + field_off) if field_off < vsize else 0

    # Table::VerifyField<T>
    def _scalar_field(self, t: int, vt: int, field_off: int, width: int) -> bool:
        fo = self._field(vt, field_off)
        return fo == 0 or ((t + fo) % width == 0 and self._in(t + fo, width))

    # Table::VerifyOffset followed by GetPointer: (ok, target position or None)
    def _offset_field(self, t: int, vt: int, field_off: int):
        fo = self._field(vt, field_off)
        if fo == 0:
            return True, None
        target = self._offset(t + fo)
        return target is not None, target

    # Verifier::VerifyVectorOrString
    def _vector(self, v, elem_size: int, string: bool = False) -> bool:
        if v is None:
            return True
        if not self._scalar(v, 4):
            return False
        n = self._u32(v)
        if not n < _MAX_BUFFER_SIZE // elem_size:
            return False
        byte_size = 4 + elem_size * n
        if not self._in(v, byte_size):
            return False
        if string:
            end = v + byte_size
            return self._in(end, 1) and self.buf[end] == 0
        return True

    def _vector_of_tables(self, v, verify_one) -> bool:
        if v is None:
            return True
        n = self._u32(v)
        for i in range(n):
            e = v + 4 + 4 * i
            if not verify_one(e + self._u32(e)):
                return False
        return True

    def _table(self, t, fields) -> bool:
        """fields: ('s', offset, width) scalar | ('v', offset, elem) vector | ('str', offset) |
        ('t', offset, verify) table | ('vt', offset, verify) vector of tables."""
        if t is None:
            return True
        vt = self._table_start(t)
        if vt is None:
            return False
        for spec in fields:
            kind, off = spec[0], spec[1]
            if kind == "s":
                if not self._scalar_field(t, vt, off, spec[2]):
                    return False
                continue
            ok, target = self._offset_field(t, vt, off)
            if not ok:
                return False
            if kind == "v":
                ok = self._vector(target, spec[2])
            elif kind == "str":
                ok = self._vector(target, 1, string=True)
            elif kind == "t":
                ok = spec[2](target)
            else:  # "vt"
                ok = self._vector(target, 4) and self._vector_of_tables(target, spec[2])
            if not ok:
                return False
        return self._end_table()

    # Field lists in the order of the generated C++ Verify() functions.
    def blob(self, t) -> bool:
        return self._table(t, (("s", 4, 1), ("s", 6, 4), ("v", 8, 1)))

    def class_info(self, t) -> bool:
        return self._table(t, (("s", 4, 1), ("str", 6), ("v", 8, 1)))

    def grid(self, t) -> bool:
        return self._table(t, (("v", 4, 4), ("s", 6, 4)))

    def intrinsics(self, t) -> bool:
        return self._table(t, tuple(("s", 4 + 2 * i, 4) for i in range(6)))

    def frame(self, t) -> bool:
        return self._table(
            t,
            (
                ("s", 4, 4),
                ("t", 6, self.blob),
                ("t", 8, self.blob),
                ("v", 10, 4),
                ("v", 12, 4),
                ("t", 14, self.intrinsics),
                ("t", 16, self.blob),
                ("v", 18, 4),
                ("v", 20, 4),
                ("s", 22, 8),
            ),
        )

    def sequence(self, t) -> bool:
        return self._table(
            t,
            (
                ("s", 4, 2),
                ("s", 6, 2),
                ("str", 8),
                ("str", 10),
                ("str", 12),
                ("t", 14, self.grid),
                ("vt", 16, self.class_info),
                ("vt", 18, self.frame),
            ),
        )

    # Verifier::VerifyBuffer<Sequence>("OCSQ")
    def buffer(self) -> bool:
        if self.size >= _MAX_BUFFER_SIZE or self.size < _MIN_BUFFER_SIZE:
            return False
        if self.buf[4:8] != FILE_IDENTIFIER:
            return False
        root = self._offset(0)
        return root is not None and self.sequence(root)


def verify_buffer(data: bytes) -> bool:
    """True when data passes the FlatBuffers structural verification for a Sequence."""
    return _Verifier(bytes(data)).buffer()


# ---------------------------------------------------------------------------------------------
# Decoding


def _text(b) -> str:
    # Strings are stored as bytes; surrogateescape keeps invalid UTF-8 round-trippable.
    return "" if b is None else b.decode("utf-8", errors="surrogateescape")


def _read_blob(blob, raw_size: int, what: str) -> bytes:
    if blob.DataIsNone():
        raise FormatError(f"{what}: no data")
    if blob.RawSize() != raw_size:
        raise FormatError(f"{what}: declares {blob.RawSize()} bytes, expected {raw_size}")
    data = blob.DataAsNumpy().tobytes() if blob.DataLength() > 0 else b""
    comp = blob.Compression()
    if comp == _Compression.None_:
        if len(data) != raw_size:
            raise FormatError(f"{what}: holds {len(data)} bytes, expected {raw_size}")
        return data
    if comp == _Compression.Zstd:
        return _zstd_decompress(data, raw_size, what)
    raise FormatError(f"{what}: unknown compression {comp}")


_MAT4_ACCESSORS = {
    "cam_to_world": "CamToWorld",
    "grid_to_world": "GridToWorld",
    "observed_cam_to_world": "ObservedCamToWorld",
    "observed_grid_to_world": "ObservedGridToWorld",
}


def _read_mat4(frame, ctx: str, field_name: str) -> np.ndarray:
    acc = _MAT4_ACCESSORS[field_name]
    none, length, arr = (getattr(frame, acc + s) for s in ("IsNone", "Length", "AsNumpy"))
    if none():
        raise FormatError(f"{ctx}: missing {field_name}")
    if length() != 16:
        raise FormatError(f"{ctx}: {field_name} has {length()} values, expected 16")
    return np.array(arr(), dtype="<f4").astype(np.float32).reshape(4, 4)


class UncheckedSequenceWarning(UserWarning):
    """A format 1.0 sequence file: it has no checksum, so damage to it cannot be detected."""


def append_trailer(body: bytes) -> bytes:
    """body + the 16-byte integrity trailer: magic, CRC-32 of body, len(body) (uint32 LE)."""
    if len(body) > 0xFFFFFFFF:
        raise FormatError("sequence file larger than 4 GiB")
    return body + TRAILER_MAGIC + struct.pack("<II", zlib.crc32(body), len(body))


def split_trailer(buf: bytes, name: str):
    """(FlatBuffer bytes, has_trailer); a trailer's length and CRC-32 are verified."""
    if len(buf) < TRAILER_SIZE or buf[-TRAILER_SIZE:-8] != TRAILER_MAGIC:
        return buf, False
    body = buf[:-TRAILER_SIZE]
    want_crc, want_size = struct.unpack("<II", buf[-8:])
    if want_size != len(body):
        raise FormatError(f"{name}: the checksum trailer covers {want_size} bytes but {len(body)} "
                          "precede it (the file is damaged)")
    crc = zlib.crc32(body)
    if crc != want_crc:
        raise FormatError(f"{name}: checksum mismatch: the trailer stores CRC-32 {want_crc:08x}, "
                          f"the bytes give {crc:08x} (the file is damaged)")
    return body, True


def decode_sequence(data, name: str = "<memory>") -> Sequence:
    """Parses the bytes of a sequence file. `name` labels error messages."""
    buf, has_trailer = split_trailer(bytes(data), name)
    if len(buf) < 8:
        raise FormatError(f"{name}: truncated: {len(buf)} bytes is too short for a sequence file")
    if buf[4:8] != FILE_IDENTIFIER:
        raise FormatError(f'{name}: not an occwm sequence file (file identifier is not "OCSQ")')
    if not _Verifier(buf).buffer():
        raise FormatError(
            f"{name}: corrupt or truncated sequence file (FlatBuffers verification failed)"
        )
    root = _fb_seq.Sequence.GetRootAs(buf, 0)
    major, minor = root.VersionMajor(), root.VersionMinor()
    if major == 0:
        raise FormatError(f"{name}: missing format version")
    if major > VERSION_MAJOR:
        raise FormatError(
            f"{name}: sequence format version {major}.{minor} is newer than this reader "
            f"({VERSION_MAJOR}.{VERSION_MINOR}); upgrade occwm"
        )
    if not has_trailer:
        if major > 1 or minor >= 1:
            raise FormatError(f"{name}: no checksum trailer, but format {major}.{minor} files end with one: "
                              "the file is truncated or damaged")
        warnings.warn(f"{name}: sequence format 1.0 carries no checksum, so damage to it cannot be "
                      "detected; rewrite it to add one (write_sequence(path, read_sequence(path)))",
                      UncheckedSequenceWarning, stacklevel=2)
    seq = Sequence(
        scene_id=_text(root.SceneId()), split=_text(root.Split()), source=_text(root.Source())
    )
    grid = root.Grid()
    if grid is None or grid.DimsIsNone():
        raise FormatError(f"{name}: missing grid spec")
    if grid.DimsLength() != 3:
        raise FormatError(f"{name}: grid spec must have 3 dimensions")
    seq.grid = GridSpec(tuple(int(grid.Dims(i)) for i in range(3)), grid.VoxelSize())
    _check_grid(seq.grid, name)
    if not root.ClassesIsNone():
        for j in range(root.ClassesLength()):
            c = root.Classes(j)
            if c.Name() is None or c.RgbIsNone() or c.RgbLength() != 3:
                raise FormatError(f"{name}: class table entry {c.Id()} lacks a name or colour")
            seq.classes.append(ClassInfo(c.Id(), _text(c.Name()), tuple(c.Rgb(k) for k in range(3))))
    if root.FramesIsNone():
        raise FormatError(f"{name}: no frames table")
    nframes = root.FramesLength()
    if nframes > MAX_FRAMES:
        raise FormatError(f"{name}: too many frames")
    dims = seq.grid.dims
    n = seq.grid.voxel_count
    for i in range(nframes):
        fin = root.Frames(i)
        ctx = f"{name}: frame {i}"
        labels_blob = fin.Labels()
        if labels_blob is None:
            raise FormatError(f"{ctx}: missing labels")
        raw = _read_blob(labels_blob, n, f"{ctx} labels")
        labels = np.frombuffer(raw, dtype=np.uint8).reshape(dims).copy()
        in_view = None
        iv_blob = fin.InView()
        if iv_blob is not None:
            bits = _read_blob(iv_blob, (n + 7) // 8, f"{ctx} in-view mask")
            in_view = unpack_bits(bits, n).reshape(dims)
        c2w = _read_mat4(fin, ctx, "cam_to_world")
        g2w = _read_mat4(fin, ctx, "grid_to_world")
        observed = oc2w = og2w = None
        obs_blob = fin.Observed()
        if obs_blob is not None:
            raw = _read_blob(obs_blob, n, f"{ctx} observed labels")
            observed = np.frombuffer(raw, dtype=np.uint8).reshape(dims).copy()
        if not fin.ObservedCamToWorldIsNone() or not fin.ObservedGridToWorldIsNone():
            oc2w = _read_mat4(fin, ctx, "observed_cam_to_world")
            og2w = _read_mat4(fin, ctx, "observed_grid_to_world")
        k = fin.Intrinsics()
        if k is None:
            raise FormatError(f"{ctx}: missing intrinsics")
        intr = Intrinsics(k.Fx(), k.Fy(), k.Cx(), k.Cy(), k.Width(), k.Height())
        seq.frames.append(
            Frame(fin.Index(), labels, c2w, g2w, intr, in_view, observed, oc2w, og2w, fin.Time())
        )
    validate_sequence(seq, name)
    return seq


def read_sequence(path) -> Sequence:
    """Reads and checks a .occseq file; raises FormatError (or OSError) naming the file."""
    p = Path(path)
    if p.is_dir():
        raise IsADirectoryError(f"{p}: is a directory, not a file")
    return decode_sequence(p.read_bytes(), str(p))


# ---------------------------------------------------------------------------------------------
# Encoding


class _Builder(flatbuffers.Builder):
    """flatbuffers.Builder whose vtable deduplication matches the C++ FlatBufferBuilder's: C++
    shares a vtable only when all its bytes are equal, the object size included; the Python
    builder keys vtables by their field offsets alone, so two tables with the same fields but a
    different size (alignment padding before an 8-byte field such as Frame.time) would share one
    in Python and not in C++. WriteVtable here is the package's (2.0.x) with the object size
    added to the key."""

    def WriteVtable(self):
        from flatbuffers import builder as _fbb

        self.PrependSOffsetTRelative(0)
        object_offset = self.Offset()
        key = []
        trim = True
        for elem in reversed(self.current_vtable):
            if elem == 0:
                if trim:
                    continue
            else:
                elem = object_offset - elem
                trim = False
            key.append(elem)
        object_size = _fbb.UOffsetTFlags.py_type(object_offset - self.objectEnd)
        key = (object_size, tuple(key))
        vt2 = self.vtables.get(key)
        if vt2 is None:
            i = len(self.current_vtable) - 1
            trailing = 0
            trim = True
            while i >= 0:
                off = 0
                elem = self.current_vtable[i]
                i -= 1
                if elem == 0:
                    if trim:
                        trailing += 1
                        continue
                else:
                    off = object_offset - elem
                    trim = False
                self.PrependVOffsetT(off)
            self.PrependVOffsetT(_fbb.VOffsetTFlags.py_type(object_size))
            vbytes = (len(self.current_vtable) - trailing + _fbb.VtableMetadataFields) * 2
            self.PrependVOffsetT(_fbb.VOffsetTFlags.py_type(vbytes))
            start = _fbb.SOffsetTFlags.py_type(len(self.Bytes) - object_offset)
            _fbb.encode.Write(_fbb.packer.soffset, self.Bytes, start,
                              _fbb.SOffsetTFlags.py_type(self.Offset() - object_offset))
            self.vtables[key] = self.Offset()
        else:
            start = _fbb.SOffsetTFlags.py_type(len(self.Bytes) - object_offset)
            self.head = _fbb.UOffsetTFlags.py_type(start)
            _fbb.encode.Write(_fbb.packer.soffset, self.Bytes, self.Head(),
                              _fbb.SOffsetTFlags.py_type(vt2 - object_offset))
        self.current_vtable = None
        return object_offset


def _u8_vector(b: flatbuffers.Builder, data) -> int:
    return b.CreateNumpyVector(np.frombuffer(bytes(data), dtype=np.uint8))


def _f32_vector(b: flatbuffers.Builder, m: np.ndarray) -> int:
    return b.CreateNumpyVector(np.ascontiguousarray(m, dtype="<f4").reshape(16))


def _blob(b: flatbuffers.Builder, raw: bytes, level: int) -> int:
    data = _u8_vector(b, _zstd_compress(raw, level))
    _fb_blob.Start(b)
    _fb_blob.AddData(b, data)
    _fb_blob.AddRawSize(b, len(raw))
    _fb_blob.AddCompression(b, _Compression.Zstd)
    return _fb_blob.End(b)


def encode_sequence(seq: Sequence, zstd_level: int = DEFAULT_ZSTD_LEVEL) -> bytes:
    """Serialises a sequence (after validate_sequence) to the bytes of a .occseq file.

    The layout reproduces encode_sequence() in sequence_io.cpp, which creates every child object
    in its own statement in this same order and adds fields in the order of the generated C++
    Create* functions, so the same content gives the same bytes from either language and with
    any C++ compiler."""
    validate_sequence(seq, "<sequence being written>")
    b = _Builder(1 << 20)
    table = seq.classes if seq.classes else default_classes()
    class_offs = []
    for c in table:
        rgb = _u8_vector(b, bytes(c.rgb))
        name = b.CreateString(c.name.encode("utf-8", errors="surrogateescape"))
        _fb_class.Start(b)
        _fb_class.AddRgb(b, rgb)
        _fb_class.AddName(b, name)
        _fb_class.AddId(b, c.id)
        class_offs.append(_fb_class.End(b))
    frame_offs = []
    observation = any(uses_format_1_2(f) for f in seq.frames)
    for f in seq.frames:
        labels = _blob(b, np.ascontiguousarray(f.labels, dtype=np.uint8).tobytes(), zstd_level)
        in_view = 0
        if f.in_view is not None:
            in_view = _blob(b, pack_bits(f.in_view), zstd_level)
        c2w = _f32_vector(b, f.cam_to_world)
        g2w = _f32_vector(b, f.grid_to_world)
        k = f.intrinsics
        _fb_intr.Start(b)
        _fb_intr.AddHeight(b, k.height)
        _fb_intr.AddWidth(b, k.width)
        _fb_intr.AddCy(b, k.cy)
        _fb_intr.AddCx(b, k.cx)
        _fb_intr.AddFy(b, k.fy)
        _fb_intr.AddFx(b, k.fx)
        intr = _fb_intr.End(b)
        # The observation channel (1.2) after the ground truth's objects, in this order.
        observed = oc2w = og2w = 0
        if f.observed is not None:
            raw = np.ascontiguousarray(f.observed, dtype=np.uint8).tobytes()
            observed = _blob(b, raw, zstd_level)
        if f.observed_cam_to_world is not None:
            oc2w = _f32_vector(b, f.observed_cam_to_world)
            og2w = _f32_vector(b, f.observed_grid_to_world)
        _fb_frame.Start(b)
        # CreateFrame adds the 8-byte time first (omitted when it is the default -1).
        _fb_frame.AddTime(b, float(f.time))
        _fb_frame.AddObservedGridToWorld(b, og2w)
        _fb_frame.AddObservedCamToWorld(b, oc2w)
        _fb_frame.AddObserved(b, observed)
        _fb_frame.AddIntrinsics(b, intr)
        _fb_frame.AddGridToWorld(b, g2w)
        _fb_frame.AddCamToWorld(b, c2w)
        _fb_frame.AddInView(b, in_view)
        _fb_frame.AddLabels(b, labels)
        _fb_frame.AddIndex(b, f.index)
        frame_offs.append(_fb_frame.End(b))
    dims = b.CreateNumpyVector(np.asarray(seq.grid.dims, dtype="<i4"))
    _fb_grid.Start(b)
    _fb_grid.AddVoxelSize(b, seq.grid.voxel_size)
    _fb_grid.AddDims(b, dims)
    grid = _fb_grid.End(b)

    def offsets_vector(offs):
        b.StartVector(4, len(offs), 4)
        for o in reversed(offs):
            b.PrependUOffsetTRelative(o)
        return b.EndVector()

    frames = offsets_vector(frame_offs)
    classes = offsets_vector(class_offs)
    source = b.CreateString(seq.source.encode("utf-8", errors="surrogateescape"))
    split = b.CreateString(seq.split.encode("utf-8", errors="surrogateescape"))
    scene_id = b.CreateString(seq.scene_id.encode("utf-8", errors="surrogateescape"))
    _fb_seq.Start(b)
    _fb_seq.AddFrames(b, frames)
    _fb_seq.AddClasses(b, classes)
    _fb_seq.AddGrid(b, grid)
    _fb_seq.AddSource(b, source)
    _fb_seq.AddSplit(b, split)
    _fb_seq.AddSceneId(b, scene_id)
    _fb_seq.AddVersionMinor(b, VERSION_MINOR if observation else VERSION_MINOR_NO_OBSERVATION)
    _fb_seq.AddVersionMajor(b, VERSION_MAJOR)
    root = _fb_seq.End(b)
    b.Finish(root, file_identifier=FILE_IDENTIFIER)
    return append_trailer(bytes(b.Output()))


def write_sequence(path, seq: Sequence, zstd_level: int = DEFAULT_ZSTD_LEVEL) -> None:
    """Validates, encodes and atomically writes seq to path."""
    write_bytes_atomic(path, encode_sequence(seq, zstd_level))


def list_sequence_files(path) -> list[Path]:
    """Sorted *.occseq files directly in a directory, or [path] if path is a file."""
    p = Path(path)
    if p.is_file():
        return [p]
    if not p.is_dir():
        raise FileNotFoundError(f"{p}: no such file or directory")
    return sorted(e for e in p.iterdir() if e.is_file() and e.suffix == EXTENSION)


def read_sequences(path) -> list[Sequence]:
    return [read_sequence(f) for f in list_sequence_files(path)]
