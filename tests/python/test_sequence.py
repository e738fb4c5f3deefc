"""The Python .occseq reader/writer (occwm.sequence): round trips, layout, validation, atomic
writes, generated code freshness, and agreement with the C++ reader/writer via the occwm CLI."""
from __future__ import annotations

import filecmp
import os
import shutil
import struct
import subprocess

import flatbuffers
import numpy as np
import pytest
import zstandard

from conftest import make_sequence, random_rigid
from occwm import sequence as S
from occwm import stats as ST
from occwm.fbs import Frame as FbFrame
from occwm.fbs import GridSpec as FbGrid
from occwm.fbs import Intrinsics as FbIntr
from occwm.fbs import Sequence as FbSeq
from occwm.fbs import VoxelBlob as FbBlob
from occwm.fbs.Sequence import Sequence as FbSequence

SMALL = (6, 5, 4)  # a small grid keeps the corruption sweeps fast


def small_sequence(seed=0, frames=2, in_view="some"):
    return make_sequence(seed=seed, frames=frames, dims=SMALL, in_view=in_view)


def with_observation(seq, seed=0):
    """seq with the observation channel (format 1.2) on its frames, in every combination:
    frame 0 observed labels and poses, frame 1 observed labels only, frame 2 poses only,
    frame 3 none (the pattern repeats)."""
    rng = np.random.default_rng(seed)
    for t, f in enumerate(seq.frames):
        kind = t % 4
        if kind in (0, 1):
            obs = f.labels.copy()
            obs[rng.random(obs.shape) < 0.3] = 255
            flip = rng.random(obs.shape) < 0.1
            obs[flip] = rng.integers(0, 12, size=int(flip.sum()), dtype=np.uint8)
            f.observed = obs
        if kind in (0, 2):
            f.observed_cam_to_world = random_rigid(rng)
            f.observed_grid_to_world = random_rigid(rng)
    return seq


def version_of(data):
    root = FbSequence.GetRootAs(data[: -S.TRAILER_SIZE], 0)
    return root.VersionMajor(), root.VersionMinor()


# ------------------------------------------------------------------------------------------
# A hand-rolled writer for files the real writer refuses to produce.


def craft(
    version=(1, 0),
    dims=(2, 2, 2),
    labels_blob=None,  # (compression, raw_size, data bytes); default: valid zstd of zeros
    frames=1,
    identifier=b"OCSQ",
    with_grid=True,
    with_frames=True,
    c2w=None,
    observed_blob=None,  # (compression, raw_size, data bytes): the observed labels, format 1.2
    oc2w=None,  # observed_cam_to_world values (any count)
    og2w=None,  # observed_grid_to_world values (any count)
):
    n = int(np.prod(dims))
    b = flatbuffers.Builder(1024)
    offs = []
    for _ in range(frames if with_frames else 0):
        comp, raw_size, data = labels_blob or (1, n, zstandard.compress(bytes(n)))
        d = b.CreateNumpyVector(np.frombuffer(data, dtype=np.uint8))
        FbBlob.Start(b)
        FbBlob.AddData(b, d)
        FbBlob.AddRawSize(b, raw_size)
        FbBlob.AddCompression(b, comp)
        blob = FbBlob.End(b)
        m = np.eye(4, dtype=np.float32).reshape(-1) if c2w is None else np.asarray(c2w, "<f4")
        cv = b.CreateNumpyVector(m.reshape(-1))
        gv = b.CreateNumpyVector(np.eye(4, dtype="<f4").reshape(-1))
        FbIntr.Start(b)
        FbIntr.AddFx(b, 500.0)
        FbIntr.AddFy(b, 500.0)
        FbIntr.AddCx(b, 320.0)
        FbIntr.AddCy(b, 240.0)
        FbIntr.AddWidth(b, 640)
        FbIntr.AddHeight(b, 480)
        intr = FbIntr.End(b)
        ob = ocv = ogv = None
        if observed_blob is not None:
            od = b.CreateNumpyVector(np.frombuffer(observed_blob[2], dtype=np.uint8))
            FbBlob.Start(b)
            FbBlob.AddData(b, od)
            FbBlob.AddRawSize(b, observed_blob[1])
            FbBlob.AddCompression(b, observed_blob[0])
            ob = FbBlob.End(b)
        if oc2w is not None:
            ocv = b.CreateNumpyVector(np.asarray(oc2w, "<f4").reshape(-1))
        if og2w is not None:
            ogv = b.CreateNumpyVector(np.asarray(og2w, "<f4").reshape(-1))
        FbFrame.Start(b)
        FbFrame.AddLabels(b, blob)
        FbFrame.AddCamToWorld(b, cv)
        FbFrame.AddGridToWorld(b, gv)
        FbFrame.AddIntrinsics(b, intr)
        if ob is not None:
            FbFrame.AddObserved(b, ob)
        if ocv is not None:
            FbFrame.AddObservedCamToWorld(b, ocv)
        if ogv is not None:
            FbFrame.AddObservedGridToWorld(b, ogv)
        offs.append(FbFrame.End(b))
    fv = None
    if with_frames:
        b.StartVector(4, len(offs), 4)
        for o in reversed(offs):
            b.PrependUOffsetTRelative(o)
        fv = b.EndVector()
    grid = None
    if with_grid:
        dv = b.CreateNumpyVector(np.asarray(dims, dtype="<i4"))
        FbGrid.Start(b)
        FbGrid.AddDims(b, dv)
        FbGrid.AddVoxelSize(b, 0.08)
        grid = FbGrid.End(b)
    sid = b.CreateString("crafted")
    FbSeq.Start(b)
    FbSeq.AddVersionMajor(b, version[0])
    FbSeq.AddVersionMinor(b, version[1])
    FbSeq.AddSceneId(b, sid)
    if grid is not None:
        FbSeq.AddGrid(b, grid)
    if fv is not None:
        FbSeq.AddFrames(b, fv)
    b.Finish(FbSeq.End(b), file_identifier=identifier)
    return bytes(b.Output())


def craft12(**kw):
    """A crafted format 1.2 file (the observation channel), with its checksum trailer."""
    return S.append_trailer(craft(version=(1, 2), **kw))


def expect_error(data, *fragments, name="<memory>"):
    with pytest.raises(S.FormatError) as ei:
        S.decode_sequence(data, name)
    msg = str(ei.value)
    assert msg.startswith(name + ": "), msg
    for f in fragments:
        assert f in msg, msg
    return msg


# ------------------------------------------------------------------------------------------
# Round trips and layout


def test_round_trip_memory_and_file(tmp_path):
    seq = make_sequence(seed=1, frames=3)
    data = S.encode_sequence(seq)
    back = S.decode_sequence(data)
    assert back == seq
    assert back.frames[1].in_view is None and back.frames[0].in_view.dtype == bool
    assert back.frames[0].labels.dtype == np.uint8 and back.frames[0].labels.shape == (60, 60, 36)
    assert back.frames[0].cam_to_world.dtype == np.float32
    assert back.frames[0].cam_to_world.shape == (4, 4)
    p = tmp_path / "a.occseq"
    S.write_sequence(p, seq)
    assert S.read_sequence(p) == seq
    assert p.read_bytes() == data
    assert os.listdir(tmp_path) == ["a.occseq"]  # no temporaries left
    assert S.list_sequence_files(tmp_path) == [p]
    assert S.list_sequence_files(p) == [p]


def test_round_trip_with_observation_channel(tmp_path):
    seq = with_observation(make_sequence(seed=2, frames=4), seed=2)
    data = S.encode_sequence(seq)
    assert version_of(data) == (1, 2)
    back = S.decode_sequence(data)
    assert back == seq
    f0, f1, f2, f3 = back.frames
    assert f0.observed.dtype == np.uint8 and f0.observed.shape == (60, 60, 36)
    assert f0.observed_cam_to_world.dtype == np.float32
    assert f0.observed_cam_to_world.shape == (4, 4) and f0.observed_grid_to_world.shape == (4, 4)
    assert f1.observed is not None and f1.observed_cam_to_world is None
    assert f1.observed_grid_to_world is None
    assert f2.observed is None and f2.observed_cam_to_world is not None
    assert f3.observed is None and f3.observed_cam_to_world is None
    assert f3.observed_grid_to_world is None
    assert [S.has_observation(f) for f in back.frames] == [True, True, True, False]
    # The helpers mirror occwm::observed_labels / observed_cam_to_world / observed_grid_to_world.
    assert S.observed_labels(f0) is f0.observed and S.observed_labels(f3) is f3.labels
    assert S.observed_cam_to_world(f0) is f0.observed_cam_to_world
    assert S.observed_cam_to_world(f1) is f1.cam_to_world
    assert S.observed_grid_to_world(f2) is f2.observed_grid_to_world
    assert S.observed_grid_to_world(f3) is f3.grid_to_world
    p = tmp_path / "obs.occseq"
    S.write_sequence(p, seq)
    assert p.read_bytes() == data and S.read_sequence(p) == seq


def test_observation_fields_take_part_in_equality():
    a = with_observation(small_sequence(frames=3))
    b = with_observation(small_sequence(frames=3))
    assert a == b
    b.frames[0].observed[0, 0, 0] ^= 1
    assert a != b
    b = with_observation(small_sequence(frames=3))
    b.frames[1].observed = None
    assert a != b
    b = with_observation(small_sequence(frames=3))
    b.frames[0].observed_grid_to_world = b.frames[0].grid_to_world.copy()
    assert a != b
    b = with_observation(small_sequence(frames=3))
    b.frames[2].observed_cam_to_world = b.frames[2].observed_grid_to_world = None
    assert a != b


def test_ground_truth_only_files_keep_version_11_and_their_bytes():
    plain = S.encode_sequence(small_sequence(frames=3))
    assert version_of(plain) == (1, 1)
    assert S.VERSION_MINOR == 2 and S.VERSION_MINOR_NO_OBSERVATION == 1
    # Any one observation field on any frame makes the file 1.2.
    for mutate in (
        lambda f: setattr(f, "observed", f.labels.copy()),
        lambda f: (setattr(f, "observed_cam_to_world", f.cam_to_world.copy()),
                   setattr(f, "observed_grid_to_world", f.grid_to_world.copy())),
    ):
        seq = small_sequence(frames=3)
        mutate(seq.frames[2])
        data = S.encode_sequence(seq)
        assert version_of(data) == (1, 2)
        # An observation equal to the ground truth is still stored: it is not "absent".
        back = S.decode_sequence(data)
        assert back == seq and back != small_sequence(frames=3)
    # Dropping the observation again gives the exact 1.1 bytes back.
    seq = S.decode_sequence(S.encode_sequence(with_observation(small_sequence(frames=3))))
    for f in seq.frames:
        f.observed = f.observed_cam_to_world = f.observed_grid_to_world = None
    assert S.encode_sequence(seq) == plain


def test_observed_blob_layout_matches_labels():
    dims = (3, 4, 5)
    labels = np.zeros(dims, dtype=np.uint8)
    obs = (np.arange(60) % 12).astype(np.uint8).reshape(dims)
    obs[2, 3, 4] = 255
    seq = S.Sequence("s", "val", "t", S.GridSpec(dims), [], [S.Frame(0, labels, observed=obs)])
    fb = FbSequence.GetRootAs(S.encode_sequence(seq), 0).Frames(0)
    assert fb.Observed().RawSize() == 60 and fb.Observed().Compression() == 1
    raw = zstandard.ZstdDecompressor().decompress(fb.Observed().DataAsNumpy().tobytes())
    assert raw == obs.tobytes()
    assert fb.ObservedCamToWorldIsNone() and fb.ObservedGridToWorldIsNone()
    uncompressed = S.decode_sequence(craft12(dims=dims,
                                           labels_blob=(0, 60, bytes(60)),
                                           observed_blob=(0, 60, obs.tobytes())))
    assert np.array_equal(uncompressed.frames[0].observed, obs)


def test_empty_class_table_is_written_as_the_standard_one():
    seq = small_sequence()
    seq.classes = []
    back = S.decode_sequence(S.encode_sequence(seq))
    assert back.classes == S.default_classes()
    assert [c.name for c in back.classes][:3] == ["empty", "ceiling", "floor"]
    assert back.classes[2].rgb == (43, 160, 4)


def test_same_input_same_bytes(tmp_path):
    a = S.encode_sequence(make_sequence(seed=4, frames=2))
    b = S.encode_sequence(make_sequence(seed=4, frames=2))
    assert a == b
    S.write_sequence(tmp_path / "x.occseq", make_sequence(seed=4, frames=2))
    assert (tmp_path / "x.occseq").read_bytes() == a
    assert a != S.encode_sequence(make_sequence(seed=5, frames=2))


def test_label_layout_is_k_fastest_and_bits_are_lsb_first():
    dims = (3, 4, 5)
    i, j, k = np.meshgrid(*(np.arange(d) for d in dims), indexing="ij")
    labels = ((i * 4 + j) * 5 + k).astype(np.uint8) % 12  # value encodes the flat index
    mask = np.zeros(dims, dtype=bool)
    mask[0, 0, 0] = mask[0, 0, 3] = mask[0, 1, 4] = True  # flat 0, 3, 9
    seq = S.Sequence("s", "val", "t", S.GridSpec(dims), [], [S.Frame(0, labels, in_view=mask)])
    data = S.encode_sequence(seq)
    fb = FbSequence.GetRootAs(data, 0).Frames(0)
    raw = zstandard.ZstdDecompressor().decompress(fb.Labels().DataAsNumpy().tobytes())
    assert raw == bytes((np.arange(60) % 12).astype(np.uint8))
    bits = zstandard.ZstdDecompressor().decompress(fb.InView().DataAsNumpy().tobytes())
    assert bits == bytes([0b00001001, 0b00000010] + [0] * 6)
    assert fb.Labels().RawSize() == 60 and fb.InView().RawSize() == 8
    assert S.pack_bits(mask) == bits
    assert np.array_equal(S.unpack_bits(bits, 60).reshape(dims), mask)
    assert np.array_equal(S.decode_sequence(data).frames[0].labels, labels)


def test_uncompressed_blobs_are_read():
    n = 8
    raw = bytes([0, 1, 2, 255, 11, 0, 3, 0])
    seq = S.decode_sequence(craft(labels_blob=(0, n, raw)))
    assert seq.frames[0].labels.reshape(-1).tolist() == list(raw)


# ------------------------------------------------------------------------------------------
# Refusals


def test_short_and_wrong_identifier():
    expect_error(b"", "truncated: 0 bytes")
    expect_error(b"OCSQ", "truncated: 4 bytes")
    data = S.encode_sequence(small_sequence())[:-S.TRAILER_SIZE]  # a file of another kind
    expect_error(data[:4] + b"XXXX" + data[8:], 'file identifier is not "OCSQ"')
    expect_error(craft(identifier=b"NOPE"), "not an occwm sequence file")


def test_truncated_files_are_refused_at_every_offset():
    seq = small_sequence(frames=2)
    data = S.encode_sequence(seq)
    refused = 0
    for cut in range(len(data)):
        try:
            back = S.decode_sequence(data[:cut], "f.occseq")
        except S.FormatError:
            refused += 1
            continue
        # Only cutting alignment padding at the very end can leave a readable file (the C++
        # verifier accepts those too), and then nothing is lost.
        assert cut >= len(data) - 3 and back == seq, cut
    assert refused >= len(data) - 3
    # Corruption detected structurally names the problem generically.
    expect_error(data[: len(data) // 2], "corrupt or truncated", name="f.occseq")


def damaged_bodies(data, rng, flips, cuts=()):
    """Copies of a file's FlatBuffer with bit flips (1-2 each) or cut at the given lengths, each
    given a fresh, matching trailer so that they reach the structural and semantic checks
    rather than being refused by the checksum."""
    body = data[: -S.TRAILER_SIZE]
    out = [S.append_trailer(body[:c]) for c in cuts]
    for _ in range(flips):
        d = bytearray(body)
        for _ in range(int(rng.integers(1, 3))):
            d[int(rng.integers(len(d)))] ^= 1 << int(rng.integers(8))
        out.append(S.append_trailer(bytes(d)))
    return out


def test_damaged_observation_files_never_escape_as_other_exceptions():
    data = S.encode_sequence(with_observation(small_sequence(frames=4)))
    rng = np.random.default_rng(3)
    accepted = 0
    cases = damaged_bodies(data, rng, 600, cuts=range(len(data) - S.TRAILER_SIZE))
    for d in cases:
        try:
            seq = S.decode_sequence(d, "f.occseq")
        except S.FormatError as e:
            assert str(e).startswith("f.occseq: ")
            continue
        accepted += 1
        S.validate_sequence(seq)  # whatever is accepted is valid
    assert accepted < len(cases) // 2


def test_bit_flips_never_escape_as_other_exceptions():
    data = S.encode_sequence(small_sequence(frames=2))
    rng = np.random.default_rng(0)
    accepted = 0
    for _ in range(600):
        d = bytearray(data)
        for _ in range(int(rng.integers(1, 3))):
            d[int(rng.integers(len(d)))] ^= 1 << int(rng.integers(8))
        try:
            seq = S.decode_sequence(bytes(d), "f.occseq")
        except S.FormatError as e:
            assert str(e).startswith("f.occseq: ")
            continue
        accepted += 1
        S.validate_sequence(seq)  # whatever is accepted is valid
    assert accepted < 600


def test_newer_major_version_is_refused_naming_both_versions():
    msg = expect_error(craft(version=(2, 3)), "version 2.3 is newer than this reader (1.2)")
    assert "upgrade" in msg
    expect_error(craft(version=(0, 0)), "missing format version")
    # A newer minor version of the same major is read.
    assert S.decode_sequence(S.append_trailer(craft(version=(1, 7)))).scene_id == "crafted"


# Issue 13 part 7: the checksum trailer (format 1.1) refuses damage anywhere.
def test_checksum_refuses_every_single_byte_change():
    data = S.encode_sequence(small_sequence())
    assert data[-16:-8] == S.TRAILER_MAGIC
    for pos in range(len(data)):
        for mask in (0x01, 0x80):
            bad = bytearray(data)
            bad[pos] ^= mask
            with pytest.raises(S.FormatError):
                S.decode_sequence(bytes(bad), "flip.occseq")


def test_checksum_refuses_a_cut_last_byte_and_an_overwritten_source():
    seq = small_sequence()
    seq.source = "occwm synth --split tiny --seed 5"
    data = S.encode_sequence(seq)
    expect_error(data[:-1], "no checksum trailer, but format 1.1 files end with one")
    at = data.index(seq.source.encode())
    over = data[:at + 6] + b"####" + data[at + 10:]
    expect_error(over, "checksum mismatch: the trailer stores CRC-32")


def test_legacy_format_10_without_trailer_reads_with_a_warning():
    seq = small_sequence()
    old = craft(version=(1, 0))
    with pytest.warns(S.UncheckedSequenceWarning, match="carries no checksum"):
        assert S.decode_sequence(old).scene_id == "crafted"
    expect_error(craft(version=(1, 1)), "no checksum trailer")
    # Rewriting adds the trailer.
    assert S.decode_sequence(S.encode_sequence(seq)) == seq


def test_structural_problems_name_the_problem():
    expect_error(craft(with_grid=False), "missing grid spec")
    expect_error(craft(dims=(2, 2)), "grid spec must have 3 dimensions")
    expect_error(craft(dims=(2, 0, 2)), "grid dimension 0 outside 1..1024")
    expect_error(craft(with_frames=False), "no frames table")
    expect_error(craft(labels_blob=(1, 7, zstandard.compress(bytes(8)))), "declares 7 bytes")
    expect_error(craft(labels_blob=(0, 8, bytes(7))), "holds 7 bytes, expected 8")
    expect_error(craft(labels_blob=(5, 8, bytes(8))), "unknown compression 5")
    expect_error(craft(labels_blob=(1, 8, b"notzstd!")), "frame 0 labels: not a zstd frame")
    expect_error(
        craft(labels_blob=(1, 8, zstandard.compress(bytes(9)))), "zstd frame declares 9 bytes"
    )
    expect_error(craft(labels_blob=(0, 8, bytes([0, 1, 2, 12, 0, 0, 0, 0]))), "label 12 at voxel 3")
    bad = np.eye(4, dtype=np.float32)
    bad[0, 0] = 2
    expect_error(craft(c2w=bad), "frame 0: cam_to_world is not a rigid transform", "orthonormal")
    bad = np.eye(4, dtype=np.float32)
    bad[1, 3] = np.nan
    expect_error(craft(c2w=bad), "element 7 is not finite")


def test_observation_channel_problems_name_the_problem():
    n = 8
    ok_blob = (1, n, zstandard.compress(bytes(n)))
    eye = np.eye(4, dtype=np.float32)
    assert S.decode_sequence(craft12(observed_blob=ok_blob, oc2w=eye,
                                                 og2w=eye)).frames[0].observed is not None
    expect_error(craft12(observed_blob=(0, n, bytes([0, 1, 2, 255, 11, 0, 12, 0]))),
                 "frame 0: observed label 12 at voxel 6 is not 0..11 or 255")
    expect_error(craft12(observed_blob=(1, 7, zstandard.compress(bytes(7)))),
                 "frame 0 observed labels: declares 7 bytes, expected 8")
    expect_error(craft12(observed_blob=(0, n, bytes(7))),
                 "frame 0 observed labels: holds 7 bytes")
    expect_error(craft12(observed_blob=(1, n, b"notzstd!")),
                 "frame 0 observed labels: not a zstd frame")
    expect_error(craft12(observed_blob=(1, n, b"")), "frame 0 observed labels")
    # One observed pose without the other: the reader names the missing one.
    expect_error(craft12(oc2w=eye), "frame 0: missing observed_grid_to_world")
    expect_error(craft12(og2w=eye), "frame 0: missing observed_cam_to_world")
    expect_error(craft12(oc2w=eye, og2w=eye.reshape(-1)[:15]),
                 "frame 0: observed_grid_to_world has 15 values, expected 16")
    bad = eye.copy()
    bad[0, 0] = 2
    expect_error(craft12(oc2w=bad, og2w=eye),
                 "frame 0: observed_cam_to_world is not a rigid transform", "orthonormal")
    bad = eye.copy()
    bad[3, 0] = 0.5
    expect_error(craft12(oc2w=eye, og2w=bad),
                 "frame 0: observed_grid_to_world is not a rigid transform", "last row")


def zstd_variants(n=8):
    """(name, blob data, accepted by ZSTD_decompress into an n-byte buffer)."""
    raw = bytes(range(n))
    frame = zstandard.compress(raw)
    nosize = zstandard.ZstdCompressor(write_content_size=False).compress(raw)
    half = zstandard.ZstdCompressor(write_content_size=False).compress(raw[: n // 2])
    rest = zstandard.compress(raw[n // 2 :])
    skippable = struct.pack("<II", 0x184D2A50, 3) + b"abc"
    return [
        ("one frame", frame, True),
        ("no content size", nosize, True),
        ("two frames", half + rest, True),
        ("frame + skippable", frame + skippable, True),
        ("trailing 2 bytes", frame + b"\0\0", False),
        ("trailing garbage", frame + b"garbage!", False),
        ("truncated", frame[:-1], False),
        ("too much output", nosize + zstandard.compress(b"x"), False),
        ("too little output", half, False),
    ]


@pytest.mark.parametrize("name,data,ok", zstd_variants(), ids=[v[0] for v in zstd_variants()])
def test_zstd_blob_semantics_follow_zstd_decompress(name, data, ok):
    f = craft(labels_blob=(1, 8, data))
    if ok:
        assert S.decode_sequence(f).frames[0].labels.reshape(-1).tolist() == list(range(8))
    else:
        expect_error(f, "frame 0 labels")


def test_writer_refuses_invalid_sequences_and_writes_nothing(tmp_path):
    def bad(mutate, *fragments):
        seq = small_sequence()
        mutate(seq)
        p = tmp_path / "bad.occseq"
        with pytest.raises(S.FormatError) as ei:
            S.write_sequence(p, seq)
        for f in fragments:
            assert f in str(ei.value), str(ei.value)
        assert not p.exists() and os.listdir(tmp_path) == []

    def set_label(s, v):
        s.frames[1].labels[1, 2, 3] = v

    bad(lambda s: set_label(s, 12), "frame 1: label 12 at voxel", "not 0..11 or 255")
    bad(lambda s: set_label(s, 254), "label 254")
    bad(lambda s: setattr(s.frames[0], "labels", s.frames[0].labels[:, :, :3]), "labels have")
    bad(lambda s: setattr(s.frames[0], "labels", s.frames[0].labels.astype(np.int32)), "uint8")
    bad(lambda s: setattr(s.frames[0], "in_view", np.ones((2, 2), bool)), "in-view mask has 4")
    bad(lambda s: s.frames[0].grid_to_world.__setitem__((3, 0), 0.5), "grid_to_world", "last row")
    bad(lambda s: s.frames[0].cam_to_world.__setitem__((0, 0), -1.0), "cam_to_world")
    bad(lambda s: setattr(s.frames[0], "intrinsics", S.Intrinsics(fx=-1)), "intrinsics")
    bad(lambda s: setattr(s.frames[0], "intrinsics", S.Intrinsics(width=0)), "pinhole")
    bad(lambda s: setattr(s, "grid", S.GridSpec((6, 5, 4), 0.0)), "voxel size")
    bad(lambda s: s.classes.append(S.ClassInfo(3, "dup", (0, 0, 0))), "class id 3 repeated")

    # The observation channel (format 1.2).
    def set_observed(s, v):
        s.frames[1].observed = s.frames[1].labels.copy()
        s.frames[1].observed[0, 1, 2] = v

    bad(lambda s: set_observed(s, 12), "frame 1: observed label 12 at voxel 6 is not 0..11 or 255")
    bad(lambda s: set_observed(s, 254), "observed label 254")
    bad(lambda s: setattr(s.frames[0], "observed", s.frames[0].labels[:, :, :3].copy()),
        "frame 0: observed labels have 90 voxels, grid needs 120")
    bad(lambda s: setattr(s.frames[0], "observed", s.frames[0].labels.astype(np.int32)),
        "observed labels must be uint8")
    pose_msg = "an observed pose needs both observed_cam_to_world and observed_grid_to_world"
    bad(lambda s: setattr(s.frames[0], "observed_cam_to_world", np.eye(4)), "frame 0: " + pose_msg)
    bad(lambda s: setattr(s.frames[1], "observed_grid_to_world", np.eye(4)), "frame 1: " + pose_msg)

    def set_poses(s, c2w, g2w):
        s.frames[0].observed_cam_to_world, s.frames[0].observed_grid_to_world = c2w, g2w

    skew = np.eye(4)
    skew[0, 1] = 0.2
    bad(lambda s: set_poses(s, skew, np.eye(4)),
        "frame 0: observed_cam_to_world is not a rigid transform: rotation is not orthonormal")
    nan = np.eye(4)
    nan[2, 3] = np.nan
    bad(lambda s: set_poses(s, np.eye(4), nan),
        "frame 0: observed_grid_to_world is not a rigid transform: element 11 is not finite")
    bad(lambda s: set_poses(s, np.eye(3), np.eye(4)), "observed_cam_to_world has 9 values")


def test_rigid_transform_problem_wording():
    m = np.eye(4, dtype=np.float32)
    assert S.rigid_transform_problem(m) == ""
    m2 = m.copy()
    m2[:3, :3] = np.diag([1, 1, -1])
    assert "determinant" in S.rigid_transform_problem(m2)
    m3 = m.copy()
    m3[0, 1] = 0.01
    assert "orthonormal" in S.rigid_transform_problem(m3)
    m4 = m.copy()
    m4[3, 3] = 2
    assert S.rigid_transform_problem(m4) == "last row is not 0 0 0 1"


# ------------------------------------------------------------------------------------------
# Atomic writes


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path, monkeypatch):
    p = tmp_path / "a.occseq"
    S.write_sequence(p, small_sequence(seed=1))
    old = p.read_bytes()

    # Invalid content: refused before anything is written.
    seq = small_sequence(seed=2)
    seq.frames[0].labels[0, 0, 0] = 99
    with pytest.raises(S.FormatError):
        S.write_sequence(p, seq)
    assert p.read_bytes() == old

    # Failure while writing / syncing / renaming: the old file stays, no temporary remains.
    for target in ("fsync", "replace"):
        def boom(*a, **k):
            raise OSError(28, "No space left on device (simulated)")

        with monkeypatch.context() as m:
            m.setattr(os, target, boom)  # occwm.fileio calls os.fsync / os.replace
            with pytest.raises(OSError, match="simulated"):
                S.write_sequence(p, small_sequence(seed=3))
        assert p.read_bytes() == old
        assert sorted(os.listdir(tmp_path)) == ["a.occseq"]

    S.write_sequence(p, small_sequence(seed=3))
    assert S.read_sequence(p) == small_sequence(seed=3)


def test_read_errors_name_the_file(tmp_path):
    p = tmp_path / "junk.occseq"
    p.write_bytes(b"\x00" * 64)
    with pytest.raises(S.FormatError, match=str(p)):
        S.read_sequence(p)
    with pytest.raises(FileNotFoundError):
        S.read_sequence(tmp_path / "missing.occseq")


# ------------------------------------------------------------------------------------------
# Generated code


def test_committed_flatc_python_code_is_current(repo_root, tmp_path):
    flatc = shutil.which("flatc")
    if flatc is None:
        pytest.skip("flatc not on PATH")
    r = subprocess.run(
        [flatc, "--python", "-o", str(tmp_path), str(repo_root / "schema" / "occseq.fbs")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    fresh = tmp_path / "occwm" / "fbs"
    committed = repo_root / "tools" / "python" / "occwm" / "fbs"
    names = sorted(p.name for p in fresh.glob("*.py"))
    assert names == sorted(p.name for p in committed.glob("*.py")), (
        "regenerate: flatc --python -o tools/python schema/occseq.fbs "
        "(then restore tools/python/occwm/__init__.py)"
    )
    version = subprocess.run([flatc, "--version"], capture_output=True, text=True).stdout.strip()
    for n in names:
        assert filecmp.cmp(fresh / n, committed / n, shallow=False), (
            f"tools/python/occwm/fbs/{n} is stale for schema/occseq.fbs ({version}); regenerate "
            "with `flatc --python -o tools/python schema/occseq.fbs` and restore "
            "tools/python/occwm/__init__.py"
        )


# ------------------------------------------------------------------------------------------
# Cross-language: the C++ reader/writer through the occwm CLI


def _cpp_stats(run_occwm_json, path):
    return run_occwm_json("stats", path, "--json")


def _compare_stats(cpp: dict, py: dict):
    for key in ("sequences", "frames", "voxels", "classes_missing"):
        assert cpp[key] == py[key], key
    for key in ("unknown_fraction", "empty_fraction_of_known", "occupied_fraction_of_known"):
        assert cpp[key] == pytest.approx(py[key], abs=1e-12), key
    assert cpp["class_share_of_occupied"].keys() == py["class_share_of_occupied"].keys()
    for name, v in py["class_share_of_occupied"].items():
        w = cpp["class_share_of_occupied"][name]
        assert (v is None and w is None) or w == pytest.approx(v, abs=1e-12), name
    if py["in_view"] is None:
        assert cpp["in_view"] is None
    else:
        for key, v in py["in_view"].items():
            assert cpp["in_view"][key] == pytest.approx(v, abs=1e-12), key
    for key in ("mean_translation_m", "mean_rotation_deg"):
        if py[key] is None:
            assert cpp[key] is None
        else:
            assert cpp[key] == pytest.approx(py[key], rel=1e-9, abs=1e-9), key
    # The observation channel's statistics (format 1.2): null in both without one.
    for group in ("observation", "odometry_drift"):
        if py[group] is None:
            assert cpp[group] is None, group
            continue
        assert cpp[group] is not None and cpp[group].keys() == py[group].keys(), group
        for key, v in py[group].items():
            w = cpp[group][key]
            if v is None or w is None:
                assert v is None and w is None, (group, key)
            elif key == "frames":
                assert w == v, (group, key)
            else:  # the metrics are exact counts; drift angles go through acos (rel 1e-9)
                assert w == pytest.approx(v, rel=1e-9, abs=1e-12), (group, key)


def test_cpp_reads_python_files_with_identical_content(tmp_path, run_occwm_json):
    # Absent classes (no tvs, no window), masks on some frames, structured unknown.
    seq = make_sequence(seed=7, frames=4, classes=(1, 2, 3, 5, 6, 7, 8, 10, 11))
    p = tmp_path / "py.occseq"
    S.write_sequence(p, seq)
    cpp = _cpp_stats(run_occwm_json, p)
    py = ST.compute_stats(seq).to_json()
    assert cpp["frames"] == 4
    assert set(cpp["classes_missing"]) == {"window", "tvs"}
    _compare_stats(cpp, py)


def test_cpp_and_python_agree_on_which_corrupt_files_to_refuse(tmp_path, run_occwm):
    """The same verdict (accept / refuse) from both readers on damaged copies of one file."""
    data = S.encode_sequence(small_sequence(frames=2))
    rng = np.random.default_rng(11)
    cases = [data[:c] for c in range(0, len(data), max(1, len(data) // 40))]
    for _ in range(80):
        d = bytearray(data)
        d[int(rng.integers(len(d)))] ^= 1 << int(rng.integers(8))
        cases.append(bytes(d))
    cases += [craft(labels_blob=(1, 8, blob)) for _, blob, _ in zstd_variants()]
    cases += [craft(version=(2, 0)), craft(version=(1, 9)), craft(with_grid=False)]
    # A file with the observation channel (format 1.2): damaged as a whole, and damaged with a
    # fresh trailer so that the damage reaches the structural checks of its new fields.
    obs = S.encode_sequence(with_observation(small_sequence(frames=4)))
    cases += [obs, obs[: len(obs) // 2]]
    for _ in range(20):
        d = bytearray(obs)
        d[int(rng.integers(len(d)))] ^= 1 << int(rng.integers(8))
        cases.append(bytes(d))
    body = len(obs) - S.TRAILER_SIZE
    cases += damaged_bodies(obs, rng, 150, cuts=range(0, body, max(1, body // 60)))
    eye = np.eye(4, dtype=np.float32)
    skew = eye.copy()
    skew[0, 1] = 0.2
    blob = (1, 8, zstandard.compress(bytes(8)))
    cases += [
        craft12(observed_blob=blob, oc2w=eye, og2w=eye),
        craft12(observed_blob=(0, 8, bytes([0, 0, 12, 0, 0, 0, 0, 0]))),
        craft12(observed_blob=(1, 7, zstandard.compress(bytes(7)))),
        craft12(oc2w=eye),
        craft12(og2w=eye),
        craft12(oc2w=eye, og2w=eye.reshape(-1)[:12]),
        craft12(oc2w=skew, og2w=eye),
    ]
    cases += [craft12(observed_blob=(1, 8, blob)) for _, blob, _ in zstd_variants()]
    p = tmp_path / "case.occseq"
    disagreements = []
    for i, d in enumerate(cases):
        p.write_bytes(d)
        cpp_ok = run_occwm("stats", p, "--json", check=False).returncode == 0
        try:
            S.decode_sequence(d, str(p))
            py_ok = True
        except S.FormatError:
            py_ok = False
        if cpp_ok != py_ok:
            disagreements.append((i, cpp_ok, py_ok))
    assert not disagreements, f"(case, C++ accepts, Python accepts): {disagreements}"


def test_python_reads_cpp_files_identically(tmp_path, run_occwm, run_occwm_json):
    """Files written by the C++ writer (occwm synth) are decoded by Python to content whose
    Python encoding is byte-identical to the C++ file, and their statistics agree."""
    out = tmp_path / "synth"
    level = 5
    run_occwm("synth", "--out", out, "--split", "tiny", "--frames", 3, "--seed", 5,
              "--threads", 1, "--zstd-level", level, "--quiet")
    files = sorted(out.rglob("*.occseq"))
    assert files, f"occwm synth wrote no .occseq under {out}"
    for f in files:
        data = f.read_bytes()
        seq = S.decode_sequence(data, str(f))
        assert len(seq.frames) == 3
        # Ground truth only: format 1.1, byte for byte as before the observation channel.
        assert version_of(data) == (1, 1)
        assert not any(S.has_observation(fr) for fr in seq.frames)
        assert S.encode_sequence(seq, zstd_level=level) == data, (
            f"{f}: Python re-encoding differs from the C++ bytes"
        )
    _compare_stats(_cpp_stats(run_occwm_json, files[0]), ST.compute_stats(S.read_sequence(files[0])).to_json())
    cpp_all = run_occwm_json("stats", out, "--json")
    py_all = ST.compute_stats_files(files_in_split_order(out)).to_json()
    _compare_stats(cpp_all, py_all)


def files_in_split_order(out):
    return [f for split in ("train", "val") for f in S.list_sequence_files(out / split)]


@pytest.mark.parametrize(
    "observer,drift",
    [("view", True), ("view", False), ("gt", True)],
    ids=["view-drift", "view", "gt-drift"],
)
def test_python_writes_cpp_bytes_for_the_observation_channel(tmp_path, run_occwm, observer,
                                                             drift):
    """Files with the observation channel written by the C++ writer (occwm synth --observer /
    --odometry-drift) are decoded by Python to content whose Python encoding is byte-identical
    to the C++ file."""
    out = tmp_path / "synth"
    level = 5
    run_occwm("synth", "--out", out, "--split", "tiny", "--frames", 3, "--seed", 5,
              "--threads", 1, "--zstd-level", level, "--observer", observer,
              *(["--odometry-drift"] if drift else []), "--quiet")
    files = sorted(out.rglob("*.occseq"))
    assert files, f"occwm synth wrote no .occseq under {out}"
    for f in files:
        data = f.read_bytes()
        assert version_of(data) == (1, 2), f
        seq = S.decode_sequence(data, str(f))
        assert len(seq.frames) == 3 and all(S.has_observation(fr) for fr in seq.frames)
        for fr in seq.frames:
            assert (fr.observed is not None) == (observer != "gt")
            assert (fr.observed_cam_to_world is not None) == drift
            assert (fr.observed_grid_to_world is not None) == drift
        if drift:
            assert any(not np.array_equal(fr.observed_cam_to_world, fr.cam_to_world)
                       for fr in seq.frames)
        assert S.encode_sequence(seq, zstd_level=level) == data, (
            f"{f}: Python re-encoding differs from the C++ bytes"
        )
        # Without its observation channel the same content is a 1.1 file again.
        for fr in seq.frames:
            fr.observed = fr.observed_cam_to_world = fr.observed_grid_to_world = None
        assert version_of(S.encode_sequence(seq, zstd_level=level)) == (1, 1)


@pytest.mark.parametrize(
    "observer,drift",
    [("view", True), ("gt", True), ("gt", False)],
    ids=["view-drift", "gt-drift", "gt"],
)
def test_observation_and_drift_statistics_match_cpp(tmp_path, run_occwm, run_occwm_json,
                                                     observer, drift):
    """`occwm stats --json` and occwm.stats agree on "observation" and "odometry_drift" for
    files written by occwm synth --observer (17 frames: the 16-frame drift is measured once per
    scene); both are null where the files carry no observed labels / no observed poses."""
    out = tmp_path / "synth"
    run_occwm("synth", "--out", out, "--split", "tiny", "--frames", 17, "--seed", 3,
              "--threads", 1, "--observer", observer, *(["--odometry-drift"] if drift else []),
              "--quiet", timeout=300)
    files = S.list_sequence_files(out / "val")
    py = ST.compute_stats_files(files).to_json()
    cpp = run_occwm_json("stats", out / "val", "--json")
    _compare_stats(cpp, py)
    if observer == "view":
        assert py["observation"]["frames"] == 17 * len(files)
        assert 0.0 < py["observation"]["known_fraction"] < 1.0
        assert py["observation"]["iou"] < py["observation"]["iou_in_view"]
    else:
        assert py["observation"] is None and cpp["observation"] is None
    if drift:
        d = py["odometry_drift"]
        assert d["per_frame_translation_m"] > 0 and d["over_16_frames_translation_m"] is not None
        assert d["over_16_frames_translation_m"] > d["per_frame_translation_m"]
    else:
        assert py["odometry_drift"] is None and cpp["odometry_drift"] is None
    _compare_stats(_cpp_stats(run_occwm_json, files[0]), ST.compute_stats(S.read_sequence(files[0])).to_json())


def test_cpp_reads_python_files_with_the_observation_channel(tmp_path, run_occwm, run_occwm_json):
    seq = with_observation(make_sequence(seed=8, frames=4), seed=8)
    p = tmp_path / "obs.occseq"
    S.write_sequence(p, seq)
    cpp = _cpp_stats(run_occwm_json, p)
    assert cpp["frames"] == 4
    _compare_stats(cpp, ST.compute_stats(seq).to_json())  # statistics are of the ground truth
    # The C++ reader refuses invalid observation channels with the same messages as Python's.
    eye = np.eye(4, dtype=np.float32)
    skew = eye.copy()
    skew[1, 0] = 0.2
    cases = [
        craft12(observed_blob=(0, 8, bytes([0, 0, 0, 0, 0, 254, 0, 0]))),
        craft12(observed_blob=(1, 9, zstandard.compress(bytes(9)))),
        craft12(observed_blob=(0, 8, bytes(6))),
        craft12(oc2w=eye),
        craft12(og2w=eye),
        craft12(oc2w=eye.reshape(-1)[:15], og2w=eye),
        craft12(oc2w=skew, og2w=eye),
        craft12(oc2w=eye, og2w=skew),
    ]
    bad = tmp_path / "bad.occseq"
    for i, d in enumerate(cases):
        bad.write_bytes(d)
        r = run_occwm("stats", bad, "--json", check=False)
        assert r.returncode != 0, i
        with pytest.raises(S.FormatError) as ei:
            S.read_sequence(bad)
        assert f"occwm: error: {ei.value}" in r.stderr, (i, r.stderr)


# ------------------------------------------------------------------------------------------
# Frame times (format 1.2) and the class table's class count (person, the people track)


def with_times(seq, times):
    for f, t in zip(seq.frames, times):
        f.time = t
    return seq


def test_frame_time_round_trip_and_version():
    seq = with_times(small_sequence(frames=3), [0.0, 0.25, 1.0 / 3.0])
    data = S.encode_sequence(seq)
    assert version_of(data) == (1, 2)  # a recorded time is a field of format 1.2
    back = S.decode_sequence(data)
    assert back == seq and [f.time for f in back.frames] == [0.0, 0.25, 1.0 / 3.0]
    assert all(S.uses_format_1_2(f) and not S.has_observation(f) for f in back.frames)
    # Times take part in equality.
    other = S.decode_sequence(data)
    other.frames[2].time = 0.5
    assert other != back
    # Not recorded (-1, the default): not stored, a 1.1 file byte for byte as before.
    plain = small_sequence(frames=3)
    assert all(f.time == -1.0 for f in plain.frames)
    assert version_of(S.encode_sequence(plain)) == (1, 1)
    assert S.encode_sequence(with_times(small_sequence(frames=3), [-1, -1, -1])) == S.encode_sequence(plain)
    # One frame's time is enough for 1.2; the others read back as -1.
    one = with_times(small_sequence(frames=3), [-1.0, 2.0, -1.0])
    data = S.encode_sequence(one)
    assert version_of(data) == (1, 2)
    assert [f.time for f in S.decode_sequence(data).frames] == [-1.0, 2.0, -1.0]


def test_frame_time_is_stored_as_a_double_field():
    seq = with_times(small_sequence(frames=2), [0.0, 7.125])
    body = S.encode_sequence(seq)[: -S.TRAILER_SIZE]
    root = FbSequence.GetRootAs(body, 0)
    assert [root.Frames(i).Time() for i in range(2)] == [0.0, 7.125]
    assert body.count(struct.pack("<d", 7.125)) == 1
    plain = S.encode_sequence(small_sequence(frames=2))[: -S.TRAILER_SIZE]
    assert FbSequence.GetRootAs(plain, 0).Frames(0).Time() == -1.0  # the schema default


def _bypass_validation(monkeypatch, seq):
    """The bytes of seq as the writer lays them out, without its checks (for files the writer
    refuses to produce)."""
    with monkeypatch.context() as m:
        m.setattr(S.io, "validate_sequence", lambda *a, **k: None)  # the encoder's own check
        return S.encode_sequence(seq)


def test_refusals_of_times_and_class_tables(tmp_path, monkeypatch, run_occwm):
    """The writer refuses invalid times, labels beyond the class table and class ids beyond 32;
    both readers refuse such files with the same message."""
    t_msg = "s is neither -1 (not recorded) nor a finite time >= 0"
    person = S.classes_with_person()

    def with_label(v, classes, observed=False):
        s = small_sequence()
        s.classes = classes
        if observed:
            s.frames[1].observed = s.frames[1].labels.copy()
            s.frames[1].observed[0, 1, 2] = v
        else:
            s.frames[1].labels[0, 1, 2] = v
        return s

    def extra_class(cid):
        s = small_sequence()
        s.classes = S.default_classes() + [S.ClassInfo(cid, "far", (1, 2, 3))]
        return s

    cases = [
        (with_times(small_sequence(), [0.0, -0.5]), f"frame 1: time -0.500000 {t_msg}"),
        (with_times(small_sequence(), [-2.0, 1.0]), f"frame 0: time -2.000000 {t_msg}"),
        (with_times(small_sequence(), [0.0, float("inf")]), f"frame 1: time inf {t_msg}"),
        (with_times(small_sequence(), [float("nan"), 0.0]), f"frame 0: time nan {t_msg}"),
        (with_label(12, S.default_classes()), "frame 1: label 12 at voxel 6 is not 0..11 or 255"),
        (with_label(13, person), "frame 1: label 13 at voxel 6 is not 0..12 or 255"),
        (with_label(13, person, observed=True),
         "frame 1: observed label 13 at voxel 6 is not 0..12 or 255"),
        (extra_class(32), "class id 32 beyond the 32 classes readers support"),
    ]
    bad = tmp_path / "bad.occseq"
    for i, (seq, msg) in enumerate(cases):
        written = tmp_path / f"written{i}.occseq"
        with pytest.raises(S.FormatError) as ei:
            S.write_sequence(written, seq)
        assert msg in str(ei.value), (i, str(ei.value))
        assert not written.exists()
        bad.write_bytes(_bypass_validation(monkeypatch, seq))
        with pytest.raises(S.FormatError) as ei:
            S.read_sequence(bad)
        assert str(ei.value) == f"{bad}: {msg}", (i, str(ei.value))
        r = run_occwm("stats", bad, "--json", check=False)
        assert r.returncode != 0 and f"occwm: error: {ei.value}" in r.stderr, (i, r.stderr)
    with pytest.raises(S.FormatError, match="time must be a number"):
        S.encode_sequence(with_times(small_sequence(), [None, 0.0]))
    # Labels of the table's classes are fine: person (12) with the person table, 0..30 with a
    # 31-class table; the largest id + 1 counts, whatever the order and the gaps.
    S.decode_sequence(S.encode_sequence(with_label(12, person)))
    assert S.class_count(person) == 13 and S.class_count([]) == 12
    s = extra_class(30)
    s.frames[0].labels[0, 0, 0] = 30
    assert S.class_count(s) == 31
    assert S.decode_sequence(S.encode_sequence(s)) == s


@pytest.fixture(scope="module")
def people_files(tmp_path_factory):
    """occwm synth --track tiny-people / tiny-view-people (val, 4 frames): 13-class tables,
    frame times, the second with the observation channel."""
    from conftest import occwm_bin_path

    out = {}
    for track in ("tiny-people", "tiny-view-people"):
        d = tmp_path_factory.mktemp(track)
        subprocess.run([str(occwm_bin_path()), "synth", "--track", track, "--seed", "1", "--frames", "4",
                        "--only", "val", "--threads", "1", "--quiet", "--out", str(d)],
                       check=True, capture_output=True, timeout=300)
        out[track] = d / "val"
    return out


@pytest.mark.parametrize("track", ["tiny-people", "tiny-view-people"])
def test_python_writes_cpp_bytes_for_people_files(people_files, run_occwm_json, track):
    files = S.list_sequence_files(people_files[track])
    assert files
    person_voxels = 0
    for f in files:
        data = f.read_bytes()
        assert version_of(data) == (1, 2), f
        seq = S.decode_sequence(data, str(f))
        assert seq.classes == S.classes_with_person() and S.class_count(seq) == 13
        times = [fr.time for fr in seq.frames]
        assert times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:])), times
        assert all(fr.observed is not None for fr in seq.frames) == (track == "tiny-view-people")
        person_voxels += sum(int((fr.labels == 12).sum()) for fr in seq.frames)
        assert S.encode_sequence(seq) == data, f"{f}: Python re-encoding differs from the C++ bytes"
        # Without times (and observation) the same content is a 1.1 file again.
        for fr in seq.frames:
            fr.time = -1.0
            fr.observed = fr.observed_cam_to_world = fr.observed_grid_to_world = None
        assert version_of(S.encode_sequence(seq)) == (1, 1)
    assert person_voxels > 0
    # The statistics, the person class's share included, agree with `occwm stats`.
    py = ST.compute_stats_files(files).to_json()
    cpp = run_occwm_json("stats", people_files[track], "--json")
    _compare_stats(cpp, py)
    assert list(py["class_share_of_occupied"])[-1] == "person"
    assert py["class_share_of_occupied"]["person"] > 0
    assert "person" in cpp["class_share_of_occupied"]
