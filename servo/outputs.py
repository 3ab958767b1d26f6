"""Checks of output paths, made before the work so that a bad one fails at once, not after it."""

from __future__ import annotations

import os
from pathlib import Path

from .errors import OutputPathError


def check_output_file(path: str | os.PathLike, option: str) -> Path:
    """Refuse an output file path that is a folder or whose folder does not exist.

    Parameters
    ----------
    path:
        Where a file will be written.
    option:
        The option that gave it (``--out``, ``--json`` ...), named in the error.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputPathError
        Naming the path, what is wrong and what to do.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{option} {path}: is a folder; pass a file name (e.g. {path / 'out'}"
                         f"{'.json' if option == '--json' else ''}) or remove the folder")
    _check_parent(path, option)
    return path


def check_output_folder(path: str | os.PathLike, option: str) -> Path:
    """Refuse an output folder path whose parent folder does not exist, or that is a file.

    Parameters
    ----------
    path:
        Where a folder of outputs will be written.
    option:
        The option that gave it (``--out`` ...), named in the error.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputPathError
        Naming the path, what is wrong and what to do.
    """
    path = Path(path)
    _check_parent(path, option)
    if path.exists() and not path.is_dir():
        raise OutputPathError(f"{option} {path}: it exists and is not a folder; choose another name")
    return path


def _check_parent(path: Path, option: str) -> None:
    """Refuse an output path whose parent folder does not exist (the error names ``option``)."""
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputPathError(f"{option} {path}: folder {parent} does not exist; create it first")
