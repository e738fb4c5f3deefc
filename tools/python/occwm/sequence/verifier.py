"""The structural verification of a sequence buffer, equivalent to flatbuffers::Verifier run on
schema/occseq.fbs (Python's flatbuffers package has none)."""
from __future__ import annotations

import struct

from .model import FILE_IDENTIFIER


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
