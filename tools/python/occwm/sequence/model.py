"""The in-memory model of a sequence file: its version constants and limits, FormatError, and
the grid, camera, class table, frame and sequence types (docs/sequence-format.md)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from occwm import classes as _cls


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

# Bounds that keep a hostile file from asking for absurd allocations (as in runtime/src/format/sequence/io.cpp).
MAX_DIM = 1024
MAX_VOXELS = 1 << 26
MAX_FRAMES = 100000


class FormatError(ValueError):
    """A file or buffer was refused: truncated, corrupt, wrong identifier, unsupported version
    or semantically invalid. The message starts with the file name (or "<memory>")."""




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
