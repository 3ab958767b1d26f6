"""The project carries the hand-model spec it needs (tests/data/spec, docs/): the documents in docs/ are
the spec copy's, and all are the same files as ../shared/spec, where that is present."""

from pathlib import Path

import pytest
from conftest import SHARED, SPEC

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_the_docs_are_the_spec_copy():
    for name in ("hand-model.md", "io-formats.md"):
        assert (DOCS / name).read_bytes() == (SPEC / name).read_bytes(), name


@pytest.mark.needs_shared("spec")
def test_the_spec_copy_matches_the_shared_spec():
    shared = SHARED / "spec"
    names = sorted(p.name for p in shared.iterdir() if p.is_file())
    assert names == sorted(p.name for p in SPEC.iterdir() if p.is_file())
    for name in names:
        assert (SPEC / name).read_bytes() == (shared / name).read_bytes(), name
    for name in ("hand-model.md", "io-formats.md"):
        assert (DOCS / name).read_bytes() == (shared / name).read_bytes(), name
