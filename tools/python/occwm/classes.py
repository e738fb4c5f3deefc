"""The semantic class table of RoboOccWorld / Occ-ScanNet, the paper's palette and grid constants.

Mirrors runtime/include/occwm/classes.h and grid.h; keep the two in step.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

EMPTY = 0
UNKNOWN = 255
# The standard table: 0 empty + 11 semantic classes. A data set's own table (Sequence.classes, a
# model's class table) may extend it: the people track appends person (12). Label values run
# 0..classes-1 of the table in use, at most MAX_CLASSES.
NUM_CLASSES = 12  # 0 empty + 11 semantic classes
NUM_SEMANTIC = 11  # classes 1..11 of the standard table
MAX_CLASSES = 32  # capacity of the metrics and readers (kMaxClasses)
PERSON = 12  # the person class the people track appends (kPerson)

GRID_DIMS = (60, 60, 36)  # (dx, dy, dz), dz = height
VOXEL_SIZE = 0.08  # metres

# Default camera at 640x480 (Occ-ScanNet's loaders rescale the 1296x968 colour camera to this).
DEFAULT_IMAGE_SIZE = (640, 480)


class ClassEntry(NamedTuple):
    id: int
    name: str
    rgb: tuple[int, int, int]


# Index = label id. Colours from the paper's figure palette; empty has no colour of its own.
CLASS_TABLE: tuple[ClassEntry, ...] = (
    ClassEntry(0, "empty", (255, 255, 255)),
    ClassEntry(1, "ceiling", (214, 8, 40)),
    ClassEntry(2, "floor", (43, 160, 4)),
    ClassEntry(3, "wall", (158, 216, 229)),
    ClassEntry(4, "window", (114, 158, 206)),
    ClassEntry(5, "chair", (204, 204, 91)),
    ClassEntry(6, "bed", (255, 186, 119)),
    ClassEntry(7, "sofa", (147, 102, 188)),
    ClassEntry(8, "table", (30, 119, 181)),
    ClassEntry(9, "tvs", (160, 188, 33)),
    ClassEntry(10, "furniture", (255, 127, 12)),
    ClassEntry(11, "objects", (196, 175, 214)),
)

# The person class appended by the people track (id PERSON; kPersonClass).
PERSON_CLASS = ClassEntry(PERSON, "person", (255, 30, 150))

CLASS_NAMES: tuple[str, ...] = tuple(c.name for c in CLASS_TABLE)
SEMANTIC_NAMES: tuple[str, ...] = CLASS_NAMES[1:]

# (256, 3) uint8 palette indexed by label (person included); unknown (255) and other labels are
# black.
PALETTE = np.zeros((256, 3), dtype=np.uint8)
for _c in (*CLASS_TABLE, PERSON_CLASS):
    PALETTE[_c.id] = _c.rgb
del _c


def valid_labels(classes: int = NUM_CLASSES) -> np.ndarray:
    """(256,) bool lookup: True for 0..classes-1 and 255."""
    out = np.zeros(256, dtype=bool)
    out[:classes] = True
    out[UNKNOWN] = True
    return out


# (256,) bool lookup of the standard table: True for 0..11 and 255.
VALID_LABEL = valid_labels(NUM_CLASSES)


def is_valid_label(v: int, classes: int = NUM_CLASSES) -> bool:
    """v is a class of a table of `classes` classes (0..classes-1) or unknown (255)."""
    return 0 <= v < classes or v == UNKNOWN


def first_invalid_label(flat: np.ndarray, classes: int = NUM_CLASSES) -> int | None:
    """Index of the first value of a uint8 array that is not 0..classes-1 or 255, or None."""
    bad = ~(VALID_LABEL if classes == NUM_CLASSES else valid_labels(classes))[flat]
    if not bad.any():
        return None
    return int(np.argmax(bad))


def class_entry(c: int) -> ClassEntry:
    """Name and colour of class c: the standard table, person, or "class" (grey) beyond them
    (occwm::class_entry)."""
    if 0 <= c < NUM_CLASSES:
        return CLASS_TABLE[c]
    if c == PERSON:
        return PERSON_CLASS
    return ClassEntry(c, "class", (128, 128, 128))


def class_names(classes: int = NUM_CLASSES) -> tuple[str, ...]:
    """The names of the semantic classes 1..classes-1 (class_entry's), in order."""
    return tuple(class_entry(c).name for c in range(1, classes))


def class_count(table) -> int:
    """The class count of a class table (entries with an .id): the largest id + 1, the standard
    table's 12 when it is empty (occwm::class_count)."""
    table = list(table)
    if not table:
        return NUM_CLASSES
    return max(int(c.id) for c in table) + 1
