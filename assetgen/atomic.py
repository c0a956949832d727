"""Atomic output: write beside the target, then rename, so no reader ever sees a half-written file."""
from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from .errors import OutputError


@contextmanager
def atomic_path(target: Path | str, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; on success it replaces ``target``.

    The temporary keeps the target's suffix (writers such as USD pick the format from it). On any
    exception the temporary is removed and ``target`` is left as it was.
    """
    target = Path(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=suffix or target.suffix, dir=target.parent)
    except OSError as error:
        raise OutputError(f"{target}: cannot write here ({error.strerror}); choose another output folder") from None
    os.close(fd)
    temp = Path(name)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(temp, 0o666 & ~umask)  # mkstemp makes 0600; outputs get the usual permissions
    try:
        yield temp
        os.replace(temp, target)
    except OSError as error:  # disk full, quota, folder removed: name the file, keep the old one
        raise OutputError(f"{target}: writing failed ({error.strerror or error}); free space or choose another output "
                          "folder, then run again") from None
    finally:
        if temp.exists():
            temp.unlink()


def write_bytes(target: Path | str, data: bytes) -> Path:
    with atomic_path(target) as temp:
        temp.write_bytes(data)
    return Path(target)


def write_text(target: Path | str, text: str) -> Path:
    return write_bytes(target, text.encode("utf-8"))
