"""Where the example-robot-data URDFs live, found from the installed package (no environment variable).

The PyPI wheel ``example-robot-data`` installs no Python module, only files under
``site-packages/cmeel.prefix/share/example-robot-data/robots/...``. The share folder is located through
the package's installed file list (:mod:`importlib.metadata`). URDF meshes are referenced as
``package://example-robot-data/robots/...``, so the *package dir* handed to Pinocchio's URDF/geometry
parser is the share folder's parent (``.../cmeel.prefix/share``).
"""

from __future__ import annotations

from functools import lru_cache
from importlib import metadata
from pathlib import Path

from .errors import RobotNotFoundError

_DISTRIBUTION = "example-robot-data"
_SHARE_SUFFIX = ("share", "example-robot-data")


@lru_cache(maxsize=1)
def example_robot_data_dir() -> Path:
    """The ``.../share/example-robot-data`` folder of the installed example-robot-data package.

    Raises
    ------
    RobotNotFoundError
        If the package is not installed or holds no ``robots`` folder.
    """
    try:
        dist = metadata.distribution(_DISTRIBUTION)
    except metadata.PackageNotFoundError:
        raise RobotNotFoundError(
            "the 'example-robot-data' package is not installed; install it with "
            "'pip install example-robot-data'"
        ) from None
    for entry in dist.files or ():
        parts = Path(str(entry)).parts
        for i in range(len(parts) - 1):
            if parts[i:i + 2] == _SHARE_SUFFIX:
                folder = Path(dist.locate_file(Path(*parts[:i + 2])))
                if (folder / "robots").is_dir():
                    return folder.resolve()
    raise RobotNotFoundError(
        "the installed 'example-robot-data' package has no share/example-robot-data/robots folder; "
        "reinstall it with 'pip install --force-reinstall example-robot-data'"
    )


def package_dir() -> Path:
    """The folder to pass to Pinocchio as package dir, so ``package://example-robot-data/...`` resolves."""
    return example_robot_data_dir().parent
