"""Opening user-supplied files safely: regular files of bounded size only.

Every file a user names (recording, config, plant file, gains file) goes through
:func:`check_regular_file` before anything is read, so a FIFO, a device (``/dev/zero``), a
directory or a dangling link is refused at once with one line naming it, and a file larger
than its limit is refused before it is read (not after the memory is gone).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import ConfigError

__all__ = ["check_regular_file", "read_bytes_bounded", "read_text_bounded", "MAX_TEXT_BYTES"]

#: Largest config / plant / gains file read (bytes): these are small text documents.
MAX_TEXT_BYTES = 64 * 1024 * 1024


def check_regular_file(path, *, label: str, max_bytes: int | None = None,
                       error=ConfigError) -> Path:
    """Return ``Path(path)`` if it names an existing regular file no larger than ``max_bytes``.

    Parameters
    ----------
    path : str or os.PathLike
    label : str
        How the file is named in messages, e.g. ``"recording 'sym.csv'"``.
    max_bytes : int, optional
        Size limit in bytes (None: no limit).
    error : type
        Exception class raised (a :class:`~identification.errors.DesignerError` subclass).

    Raises
    ------
    error
        Missing file, dangling link, directory, FIFO, socket, device, unreadable, or too large.
        ``os.stat`` never blocks on a FIFO (only ``open`` would), so nothing hangs.
    """
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        if p.is_symlink():
            raise error(f"{label}: is a dangling symbolic link ({p} -> {os.readlink(p)})") from None
        raise error(f"{label}: file not found ({p})") from None
    except PermissionError:
        raise error(f"{label}: permission denied ({p})") from None
    except OSError as exc:
        raise error(f"{label}: cannot be accessed ({exc.strerror or exc.__class__.__name__})") from None
    mode = st.st_mode
    if not stat.S_ISREG(mode):
        kind = ("a directory" if stat.S_ISDIR(mode) else "a FIFO (named pipe)" if stat.S_ISFIFO(mode)
                else "a socket" if stat.S_ISSOCK(mode) else "a device" if (stat.S_ISCHR(mode) or
                                                                          stat.S_ISBLK(mode))
                else "not a regular file")
        raise error(f"{label}: expected a regular file, got {kind} ({p})")
    if max_bytes is not None and st.st_size > max_bytes:
        raise error(f"{label}: file is {st.st_size:,} bytes, larger than the {max_bytes:,}-byte limit "
                    "for this kind of file")
    if not os.access(p, os.R_OK):
        raise error(f"{label}: permission denied ({p})")
    return p


def read_bytes_bounded(path, *, label: str, max_bytes: int = MAX_TEXT_BYTES, error=ConfigError) -> bytes:
    """Read a regular file of at most ``max_bytes`` (checked before and while reading)."""
    p = check_regular_file(path, label=label, max_bytes=max_bytes, error=error)
    try:
        with p.open("rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"{label}: cannot be read ({exc.strerror or exc.__class__.__name__})") from None
    if len(data) > max_bytes:  # grew since the stat
        raise error(f"{label}: file is larger than the {max_bytes:,}-byte limit for this kind of file")
    return data


def read_text_bounded(path, *, label: str, max_bytes: int = MAX_TEXT_BYTES, error=ConfigError) -> str:
    """Read a UTF-8 text file (a leading BOM is dropped) of at most ``max_bytes``."""
    data = read_bytes_bounded(path, label=label, max_bytes=max_bytes, error=error)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{label}: not UTF-8 text (invalid byte at offset {exc.start})") from None
