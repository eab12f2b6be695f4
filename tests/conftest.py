import io
import json
import tomllib
from contextlib import redirect_stdout
from pathlib import Path

import pytest

from vinedesign.cli import main

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "parts" / "two-tape-prototype.toml"

#: A roller motor three times as fast with a quarter of the reference encoder's counts (7 per motor
#: revolution, 0.056 mm a count): the simulated board runs in real time, so an end-to-end run grows
#: its metres in a third of the time while the encoder stays below the reference's edge rate.
QUICK_DRIVE = ["operation.growth_speed_mm_per_s=450", "roller_motor.no_load_speed_rpm=300",
               "roller_motor.encoder_counts_per_motor_rev=7"]


def cli_json(args: list[str]) -> dict:
    """Run one vinedesign command in-process; it must exit 0, and its stdout is one JSON object."""
    buf = io.StringIO()
    with redirect_stdout(buf):
        code = main(args)
    assert code == 0, f"vinedesign {' '.join(args)} exited {code}"
    return json.loads(buf.getvalue())


def sets(items: list[str]) -> list[str]:
    """``--set`` arguments for ``section.key=value`` items."""
    return [a for item in items for a in ("--set", item)]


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
