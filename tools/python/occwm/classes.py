"""The semantic class table of RoboOccWorld / Occ-ScanNet, the paper's palette and grid constants.

Mirrors runtime/include/occwm/classes.h and grid.h; keep the two in step.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

EMPTY = 0
UNKNOWN = 255
NUM_CLASSES = 12  # 0 empty + 11 semantic classes
NUM_SEMANTIC = 11  # classes 1..11, the ones mIoU averages over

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

CLASS_NAMES: tuple[str, ...] = tuple(c.name for c in CLASS_TABLE)
SEMANTIC_NAMES: tuple[str, ...] = CLASS_NAMES[1:]

# (256, 3) uint8 palette indexed by label; unknown (255) and invalid labels are black.
PALETTE = np.zeros((256, 3), dtype=np.uint8)
for _c in CLASS_TABLE:
    PALETTE[_c.id] = _c.rgb
del _c

# (256,) bool lookup: True for 0..11 and 255.
VALID_LABEL = np.zeros(256, dtype=bool)
VALID_LABEL[:NUM_CLASSES] = True
VALID_LABEL[UNKNOWN] = True


def is_valid_label(v: int) -> bool:
    return 0 <= v < NUM_CLASSES or v == UNKNOWN


def first_invalid_label(flat: np.ndarray) -> int | None:
    """Index of the first value of a uint8 array that is not 0..11 or 255, or None."""
    bad = ~VALID_LABEL[flat]
    if not bad.any():
        return None
    return int(np.argmax(bad))
