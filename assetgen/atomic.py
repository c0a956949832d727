"""Atomic output: write beside the target, then rename, so no reader ever sees a half-written file."""
from __future__ import annotations

import itertools
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from .errors import OutputError

_NAMES = itertools.count()  # the temporaries' serial numbers in this process (with its pid: unique between processes)
_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)


def _temporary(target: Path, suffix: str | None) -> tuple[int, str]:
    """(an open descriptor, its path) of a new empty file beside ``target``, named ``.STEM.PID-N.SUFFIX`` (the
    target's suffix, which writers such as USD read the format from). Created with mode 0o666 less the umask, as
    any new file (``open`` applies the umask), so no chmod follows; the folder is made only when it is missing."""
    folder = target.parent
    head = f".{target.stem}.{os.getpid()}-"
    tail = target.suffix if suffix is None else suffix
    for attempt in range(100):
        name = os.path.join(folder, f"{head}{next(_NAMES)}{tail}")
        try:
            return os.open(name, _FLAGS, 0o666), name
        except FileExistsError:  # a temporary left by a killed process of the same pid
            continue
        except FileNotFoundError:
            if attempt:
                raise
            folder.mkdir(parents=True, exist_ok=True)
            try:
                return os.open(name, _FLAGS, 0o666), name
            except FileExistsError:
                continue
    raise FileExistsError(f"no free temporary name beside {target}")


def _created(target: Path, suffix: str | None) -> tuple[int, str]:
    try:
        return _temporary(target, suffix)
    except OSError as error:
        raise OutputError(f"{target}: cannot write here ({error.strerror or error}); choose another output folder") from None


def _failed(target: Path, error: OSError) -> OutputError:
    """Disk full, quota, folder removed: name the file, keep the old one."""
    return OutputError(f"{target}: writing failed ({error.strerror or error}); free space or choose another output "
                       "folder, then run again")


@contextmanager
def _replacing(target: Path, suffix: str | None) -> Iterator[tuple[int, str]]:
    """(descriptor, path) of a new temporary beside ``target`` that replaces it when the block succeeds; on any
    exception it is removed and ``target`` is left as it was. The caller closes the descriptor."""
    fd, name = _created(target, suffix)
    done = False
    try:
        yield fd, name
        os.replace(name, target)
        done = True
    except OSError as error:
        raise _failed(target, error) from None
    finally:
        if not done:
            try:
                os.unlink(name)
            except FileNotFoundError:
                pass


@contextmanager
def atomic_path(target: Path | str, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; on success it replaces ``target``.

    The temporary keeps the target's suffix (writers such as USD pick the format from it). On any
    exception the temporary is removed and ``target`` is left as it was.
    """
    with _replacing(Path(target), suffix) as (fd, name):
        os.close(fd)
        yield Path(name)


def _write_all(fd: int, data: bytes) -> None:
    view, written = memoryview(data).cast("B"), 0
    while written < len(view):  # a write may take part of it
        written += os.write(fd, view[written:])


def write_bytes(target: Path | str, data: bytes) -> Path:
    """``data`` at ``target``, atomically (``atomic_path``), written through the descriptor that created it."""
    target = Path(target)
    with _replacing(target, None) as (fd, _):
        try:
            _write_all(fd, data)
        finally:
            os.close(fd)
    return target


def write_text(target: Path | str, text: str) -> Path:
    return write_bytes(target, text.encode("utf-8"))
