"""Atomic file writing: a reader never sees a half-written file."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from footms.io.errors import FootmsInputError


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically.

    The text goes to a temporary file in the same folder, is flushed and
    fsync'ed, then moved over ``path`` with :func:`os.replace`. Line endings are
    written as given (``\\n``), never translated.

    Parameters
    ----------
    path : path-like
        Destination file. Its folder must exist.
    text : str
        Full file contents.
    encoding : str
        Text encoding, UTF-8 by default.

    Returns
    -------
    Path
        The destination path.
    """
    dest = Path(path)
    folder = dest.parent if str(dest.parent) else Path(".")
    if not folder.is_dir():
        raise FootmsInputError(
            f"{dest}: folder {folder} does not exist; create it before writing"
        )
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding=encoding, newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp makes the file private (0600); give it a normal data-file mode.
        mode = dest.stat().st_mode & 0o777 if dest.exists() else 0o644
        os.chmod(tmp, mode)
        os.replace(tmp, dest)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return dest
