from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[2] / "shared"
SPEC = SHARED / "spec"
DATA = SHARED / "data"


@pytest.fixture(scope="session")
def model():
    from handposture.model import load_hand_model

    return load_hand_model()


@pytest.fixture(scope="session")
def spec_dir() -> Path:
    if not SPEC.is_dir():
        pytest.skip(f"shared spec folder {SPEC} not present")
    return SPEC


@pytest.fixture(scope="session")
def data_dir() -> Path:
    if not DATA.is_dir():
        pytest.skip(f"shared sample data folder {DATA} not present")
    return DATA
