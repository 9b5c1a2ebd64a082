"""Small file helpers shared by every layer: atomic writes (no partial output files)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def write_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.exists() or p.is_symlink():
        import errno
        import stat

        try:
            mode = os.stat(p).st_mode
        except OSError:
            mode = 0
        if not stat.S_ISREG(mode):  # a device, a FIFO, a directory: never replaced by a file
            raise OSError(errno.EINVAL, "not a regular file: refusing to replace it", str(p))
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=parent)
    except OSError as exc:  # name the file the user asked for, not the temporary one
        raise OSError(exc.errno, exc.strerror, str(p)) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # as an ordinary new file, not mkstemp's 0600
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
