"""Atomic file writes shared by every writer in the package (sequence files, checkpoints,
exports, logs): a temporary file in the same directory, flushed and fsynced, then renamed over
the target, so a crash or an error leaves either the old file or the new one, never a torn one."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def write_bytes_atomic(path, data: bytes) -> None:
    """Writes data to path atomically: a temporary file in the same directory, flushed and
    fsynced, then renamed over path. On failure the old file (if any) is left untouched and the
    temporary file is removed."""
    p = Path(path)
    directory = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".tmp-{p.name}-", dir=directory)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the usual permissions
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
