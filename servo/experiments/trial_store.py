"""A results file that keeps every finished grasp trial, so that an interrupted sweep resumes.

:class:`TrialStore` is a JSON Lines file, one finished trial (one seed and feature set) a line, appended
and flushed to disk as each trial completes. A line is keyed by the trial's seed, its feature set and
the hash of everything else the trial depends on (:func:`config_hash`: the :class:`TrialConfig`
without its list of feature sets, the setup file's bytes and the package version), so a sweep with
another configuration never takes a stored result, and a resumed sweep never recomputes a finished
seed. A line cut short by a kill is dropped when the file is opened (that trial runs again).

Unlike the other outputs this file is appended to in place: it is a log, and each complete line stands
on its own.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from collections.abc import Iterable
from importlib import metadata
from pathlib import Path

import numpy as np

from ..errors import TrialStoreError
from .report import json_safe
from .trial_config import TrialConfig, TrialResult

#: Format tag of a results line (changed if a line's meaning changes).
STORE_FORMAT = "handservo-trial-1"


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot hash a {type(value).__name__}")


def _package_version() -> str:
    try:
        return metadata.version("handservo")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a bare source tree
        return "unknown"


def config_hash(config: TrialConfig) -> str:
    """The hash of what a trial's result depends on besides its seed and feature set.

    The configuration's fields (but ``feature_sets``: one feature set's result does not depend on
    which others run), the contents of its setup file (not only its name) and the package version.

    Raises
    ------
    TrialStoreError
        If the setup file cannot be read.
    """
    fields = dataclasses.asdict(config)
    fields.pop("feature_sets")
    if config.setup_path is not None:
        try:
            fields["setup_sha256"] = hashlib.sha256(Path(config.setup_path).read_bytes()).hexdigest()
        except OSError as exc:
            raise TrialStoreError(f"--setup {config.setup_path}: cannot read it ({exc.strerror})") from None
    fields["version"] = _package_version()
    text = json.dumps(fields, sort_keys=True, default=_plain, allow_nan=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _result_from(obj: dict) -> TrialResult | None:
    """A stored line's result, or None when the line is not one (another format, missing fields)."""
    if obj.get("format") != STORE_FORMAT or not isinstance(obj.get("result"), dict):
        return None
    names = {f.name: f for f in dataclasses.fields(TrialResult)}
    values = {}
    for key, value in obj["result"].items():
        if key not in names:
            return None
        if value is None and names[key].type in ("float", float):
            value = math.nan  # NaN is stored as null
        if key == "object_center_m":
            if not isinstance(value, list) or len(value) != 3:
                return None
            value = tuple(math.nan if v is None else float(v) for v in value)
        values[key] = value
    try:
        return TrialResult(**values)
    except TypeError:
        return None


class TrialStore:
    """Finished trials of one configuration, read from and appended to a JSON Lines file.

    Parameters
    ----------
    path:
        The results file; created if missing (its folder must exist).
    config:
        The sweep's configuration; only lines of the same :func:`config_hash` are taken.

    Raises
    ------
    TrialStoreError
        If ``path`` is a folder, its folder does not exist, or it cannot be read.
    """

    def __init__(self, path: str | os.PathLike, config: TrialConfig):
        self.path = Path(path)
        self.config_hash = config_hash(config)
        self.results: dict[tuple[int, str], TrialResult] = {}
        if self.path.is_dir():
            raise TrialStoreError(f"--results {self.path}: is a folder; pass a file name, e.g. "
                             f"{self.path / 'trials-results.jsonl'}")
        folder = self.path.parent if str(self.path.parent) else Path(".")
        if not folder.is_dir():
            raise TrialStoreError(f"--results {self.path}: folder {folder} does not exist; create it first")
        if self.path.exists():
            self._load()

    def _load(self) -> None:
        try:
            data = self.path.read_bytes()
        except OSError as exc:
            raise TrialStoreError(f"--results {self.path}: cannot read it ({exc.strerror})") from None
        complete = data[: data.rfind(b"\n") + 1]
        if len(complete) != len(data):  # a line cut short by a kill: drop it, that trial runs again
            with open(self.path, "r+b") as handle:
                handle.truncate(len(complete))
        for raw in complete.splitlines():
            try:
                obj = json.loads(raw)
            except (ValueError, RecursionError):
                continue
            try:
                result = _result_from(obj) if isinstance(obj, dict) else None
            except (TypeError, ValueError):  # a line of this format with a bad value: run it again
                result = None
            if result is not None and obj.get("config") == self.config_hash:
                self.results[(result.seed, result.feature_set)] = result

    def missing(self, seed: int, feature_sets: Iterable[str]) -> tuple[str, ...]:
        """The feature sets of ``seed`` not stored yet, in the given order."""
        return tuple(fs for fs in feature_sets if (int(seed), fs) not in self.results)

    def stored(self, seed: int, feature_sets: Iterable[str]) -> list[TrialResult]:
        """The stored results of ``seed`` for those of ``feature_sets`` that are stored."""
        return [self.results[(int(seed), fs)] for fs in feature_sets if (int(seed), fs) in self.results]

    def add(self, results: Iterable[TrialResult]) -> None:
        """Append finished results and flush them to disk (they survive a kill from then on)."""
        lines = []
        for result in results:
            self.results[(result.seed, result.feature_set)] = result
            lines.append(json.dumps({"format": STORE_FORMAT, "config": self.config_hash,
                                     "seed": result.seed, "feature_set": result.feature_set,
                                     "result": json_safe(result.to_dict())}, allow_nan=False))
        if not lines:
            return
        with open(self.path, "a", encoding="utf-8") as handle:
            handle.write("".join(line + "\n" for line in lines))
            handle.flush()
            os.fsync(handle.fileno())
