"""Reading an input file's bytes or text, with the one message footms gives when it is missing.

* :func:`read_input_bytes`: the bytes of a file the user named.
* :func:`read_input_text`: its text, UTF-8 or else Latin-1 (as motion-capture software writes it).
"""
from __future__ import annotations

from pathlib import Path

from footms.io.errors import FootmsInputError

__all__ = ["read_input_bytes", "read_input_text"]


def read_input_bytes(path: Path, what: str) -> bytes:
    """The bytes of ``path``; a missing file is a :class:`FootmsInputError` naming ``what`` it is.

    Parameters
    ----------
    path : pathlib.Path
        The file the user named (relative paths are relative to the working folder).
    what : str
        What the file is, for the message (``"Storage file"``, ``"marker file"``).
    """
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise FootmsInputError(
            f"{path}: {what} not found; fix the path (relative paths are relative to {Path.cwd()})"
        ) from None


def read_input_text(path: Path, what: str) -> str:
    """The text of ``path``: UTF-8, else Latin-1 (never fails on a byte); see :func:`read_input_bytes`."""
    raw = read_input_bytes(path, what)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")
