"""The voxel blobs' codec: bit packing and zstd framing, as runtime/src/format/zstd_codec.cpp."""
from __future__ import annotations

import struct

import numpy as np
import zstandard

from .model import FormatError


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
    format/zstd_codec.cpp): the first frame's declared size must match, every frame in the blob is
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
