"""Decoding and encoding .occseq files (the trailer, the FlatBuffers layout of the C++ writer),
reading and atomic writing."""
from __future__ import annotations

import struct
import warnings
import zlib
from pathlib import Path

import flatbuffers
import numpy as np

from occwm.fileio import write_bytes_atomic
from occwm.fbs import ClassInfo as _fb_class
from occwm.fbs import Frame as _fb_frame
from occwm.fbs import GridSpec as _fb_grid
from occwm.fbs import Intrinsics as _fb_intr
from occwm.fbs import Sequence as _fb_seq
from occwm.fbs import VoxelBlob as _fb_blob
from occwm.fbs.Compression import Compression as _Compression
from .model import (
    ClassInfo,
    DEFAULT_ZSTD_LEVEL,
    EXTENSION,
    FILE_IDENTIFIER,
    FormatError,
    Frame,
    GridSpec,
    Intrinsics,
    MAX_FRAMES,
    Sequence,
    TRAILER_MAGIC,
    TRAILER_SIZE,
    VERSION_MAJOR,
    VERSION_MINOR,
    VERSION_MINOR_NO_OBSERVATION,
    default_classes,
    uses_format_1_2,
)
from .validate import _check_grid, validate_sequence
from .codec import _zstd_compress, _zstd_decompress, pack_bits, unpack_bits
from .verifier import _Verifier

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

    The layout reproduces encode_sequence() in format/sequence/io.cpp, which creates every child object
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
