import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "parts" / "two-tape-prototype.toml"


@pytest.fixture(scope="session")
def reference_path() -> Path:
    return REFERENCE


@pytest.fixture(scope="session")
def reference():
    from vinedesign.device import load_design

    return load_design(REFERENCE)


@pytest.fixture
def reference_raw() -> dict:
    """The reference design as a fresh, mutable TOML dict."""
    return tomllib.loads(REFERENCE.read_text())
