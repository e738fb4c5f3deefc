"""Reader and writer for occwm sequence files (.occseq), matching runtime/src/format/sequence/io.cpp.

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

The package: model.py (the types and constants), validate.py (the checks), codec.py (bits and
zstd), verifier.py (the FlatBuffers structural verifier), io.py (decode, encode, read, write).
"""

from __future__ import annotations

from occwm.fileio import write_bytes_atomic  # noqa: F401

from .model import (  # noqa: F401
    VERSION_MAJOR,
    VERSION_MINOR,
    VERSION_MINOR_NO_OBSERVATION,
    EXTENSION,
    FILE_IDENTIFIER,
    FormatError,
    Intrinsics,
    GridSpec,
    ClassInfo,
    Frame,
    Sequence,
    observed_labels,
    observed_cam_to_world,
    observed_grid_to_world,
    has_observation,
    uses_format_1_2,
    default_classes,
    classes_with_person,
    class_count,
    DEFAULT_ZSTD_LEVEL,
    TRAILER_MAGIC,
    TRAILER_SIZE,
    MAX_DIM,
    MAX_VOXELS,
    MAX_FRAMES,
)
from .validate import (  # noqa: F401
    validate_sequence,
    rigid_transform_problem,
)
from .codec import (  # noqa: F401
    pack_bits,
    unpack_bits,
)
from .verifier import (  # noqa: F401
    verify_buffer,
)
from .io import (  # noqa: F401
    encode_sequence,
    decode_sequence,
    read_sequence,
    write_sequence,
    list_sequence_files,
    read_sequences,
    UncheckedSequenceWarning,
    append_trailer,
    split_trailer,
)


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
    "TRAILER_MAGIC",
    "TRAILER_SIZE",
    "MAX_DIM",
    "MAX_VOXELS",
    "MAX_FRAMES",
    "UncheckedSequenceWarning",
    "append_trailer",
    "split_trailer",
]
