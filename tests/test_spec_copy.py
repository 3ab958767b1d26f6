"""The project carries the hand-model spec it needs (tests/data/spec, docs/): the same files as
../shared/spec, where that is present."""

from pathlib import Path

import pytest
from conftest import SHARED, SPEC

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_the_spec_copy_matches_the_shared_spec():
    shared = SHARED / "spec"
    if not shared.is_dir():
        pytest.skip("no ../shared/spec to compare the copy with")
    names = sorted(p.name for p in shared.iterdir() if p.is_file())
    assert names == sorted(p.name for p in SPEC.iterdir() if p.is_file())
    for name in names:
        assert (SPEC / name).read_bytes() == (shared / name).read_bytes(), name
    for name in ("hand-model.md", "io-formats.md"):
        assert (DOCS / name).read_bytes() == (shared / name).read_bytes(), name
