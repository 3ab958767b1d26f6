"""Atomic file output: write to a temporary file beside the target, then rename.

A reader never sees a half-written file, and a failure leaves the previous file (if any) untouched.
The file (or folder) that appears has the user's normal mode: that of the file it replaces, or else
``0666 & ~umask`` (``0777 & ~umask`` for a folder), not the 0600/0700 of ``mkstemp``/``mkdtemp``.
Temporary names are short (``.NAME.XXXXXXXX.tmp`` with ``NAME`` cut to :data:`TEMP_STEM_CHARS`), so any
legal target name (up to 255 bytes) can be written.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import stat
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

#: Characters of the target's name kept in a temporary name (so it stays far below 255 bytes).
TEMP_STEM_CHARS = 24

#: Longest suffix kept on a temporary file (a longer "suffix" is part of a name, not a format).
TEMP_SUFFIX_CHARS = 16


def current_umask() -> int:
    """The process's umask (read from ``/proc`` where possible, so it is never changed, even briefly)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def default_file_mode() -> int:
    """``0666 & ~umask``: the mode ``open(path, "w")`` would give a new file."""
    return 0o666 & ~current_umask()


def default_folder_mode() -> int:
    """``0777 & ~umask``: the mode ``mkdir`` would give a new folder."""
    return 0o777 & ~current_umask()


def _folder_of(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def _temp_prefix(name: str) -> str:
    return f".{name[:TEMP_STEM_CHARS]}."


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back for the block (in the main thread): their handlers are swapped
    for a recorder, and a signal that arrived meanwhile is handed to its own handler when the block
    ends. A temporary created inside the block is then known to the cleanup that follows before the
    signal's exception can be raised. (Blocking the signal with ``pthread_sigmask`` is not enough: the
    kernel hands a process-wide signal to any thread that does not block it, and Python runs its
    handler in the main thread all the same.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    held = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, lambda signum, frame: caught.append(signum)) for s in held}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        for s in dict.fromkeys(caught):
            handler = previous[s]
            if callable(handler):
                handler(s, None)
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), s)


def make_temp_folder(target: str | os.PathLike) -> Path:
    """Create a hidden temporary folder beside ``target`` (to be renamed onto it), mode ``0777 & ~umask``."""
    target = Path(target)
    tmp = Path(tempfile.mkdtemp(prefix=_temp_prefix(target.name), suffix=".tmp", dir=_folder_of(target)))
    os.chmod(tmp, default_folder_mode())
    return tmp


def _final_mode(path: Path) -> int:
    """The mode of the file at ``path`` if there is one, else the default file mode."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        return default_file_mode()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block succeeds.

    Parameters
    ----------
    path:
        Final destination. Its folder must exist.
    suffix:
        Suffix of the temporary file (some writers, such as ``cv2.imwrite`` or
        ``cv2.FileStorage``, choose the format from it). Defaults to the suffix of ``path``.

    Raises
    ------
    FileNotFoundError
        If the folder does not exist.
    OSError
        From the block or the rename; an error about the temporary file names ``path`` instead.
    """
    path = Path(path)
    folder = _folder_of(path)
    if not folder.is_dir():
        raise FileNotFoundError(f"cannot write {path}: folder {folder} does not exist; create it first")
    if suffix is None:
        suffix = path.suffix if len(path.suffix) <= TEMP_SUFFIX_CHARS else ""
    tmp_path = None
    try:
        # Created with signals held back and inside the try: a signal delivered as they are let
        # through again finds the file known to the cleanup below.
        with signals_deferred():
            fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(path.name), suffix=f".tmp{suffix}", dir=folder)
            os.close(fd)
            tmp_path = Path(tmp)
        yield tmp_path
        os.chmod(tmp_path, _final_mode(path))
        os.replace(tmp_path, path)
    except OSError as exc:
        if tmp_path is not None:
            _remove(tmp_path)
            if exc.filename is not None and str(exc.filename) == str(tmp_path):
                exc.filename = str(path)  # the user knows the target, not our temporary name
        raise
    except BaseException:
        if tmp_path is not None:
            _remove(tmp_path)
        raise


def _remove(path: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        path.unlink()


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", encoding: str | None = "utf-8"):
    """Open a temporary file for writing and rename it onto ``path`` when the block succeeds."""
    if "b" in mode:
        encoding = None
    with atomic_path(path) as tmp, open(tmp, mode, encoding=encoding) as handle:
        yield handle


def replace_folder(new: Path, out: Path) -> None:
    """Rename the folder ``new`` onto ``out``; an existing ``out`` is moved aside first, removed after,
    and put back if the second rename fails or is interrupted."""
    if not out.exists():
        os.replace(new, out)
        return
    old = make_temp_folder(out)
    old.rmdir()
    os.replace(out, old)
    try:
        os.replace(new, out)
    except BaseException:
        with contextlib.suppress(OSError):
            os.replace(old, out)
        raise
    shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def atomic_folder(target: str | os.PathLike, marker: str | None = None) -> Iterator[Path]:
    """Yield a hidden temporary folder beside ``target``; swap it in for ``target`` as a whole when the
    block succeeds, remove it otherwise (an error, Ctrl-C, SIGTERM): ``target`` then holds the old set of
    files or the new one, never a mix, and a ``target`` that did not exist does not appear.

    Parameters
    ----------
    target:
        The output folder. Its parent must exist.
    marker:
        A file name an existing, non-empty ``target`` must hold to be replaced (a previous output of
        the same kind), so that a folder of other files is never swept away.

    Raises
    ------
    FileNotFoundError, NotADirectoryError, FileExistsError
        The parent folder is missing, ``target`` is a file, or it holds other files (no ``marker``).
    """
    target = Path(target)
    folder = _folder_of(target)
    if not folder.is_dir():
        raise FileNotFoundError(f"cannot write {target}: folder {folder} does not exist; create it first")
    if target.exists() and not target.is_dir():
        raise NotADirectoryError(f"cannot write {target}: it exists and is not a folder; choose another name")
    if target.is_dir() and any(target.iterdir()) and marker and not (target / marker).exists():
        raise FileExistsError(f"{target} holds other files (no {marker}); it would be replaced as a whole: "
                              "choose a new or empty folder")
    tmp = None
    try:
        with signals_deferred():  # see atomic_path: created inside the try, signals held back
            tmp = make_temp_folder(target)
        yield tmp
        replace_folder(tmp, target)
    finally:
        if tmp is not None:
            with signals_deferred():
                shutil.rmtree(tmp, ignore_errors=True)
