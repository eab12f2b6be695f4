"""Accepted means buildable and clear: every design the loader accepts builds every part as one
valid body and passes the assembly check in every state; every design it refuses names a key.

Hypothesis draws designs two ways (as ``studies/07_acceptance.py`` does at scale: 500 designs, the
figures are in docs/design-file.md): one key resampled over its whole schema range, and four
geometry keys at once within +/- 30 % of the reference. The mesh check is the referee of the
loader's analytic rules. Each accepted design costs a build and a check (about 1 s), so the test
draws few.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vinedesign.device import load_design

spec = importlib.util.spec_from_file_location("acceptance", Path(__file__).resolve().parents[1] / "studies" / "07_acceptance.py")
acceptance = importlib.util.module_from_spec(spec)
spec.loader.exec_module(acceptance)
BASE = load_design()
FIELDS = acceptance.numeric_fields()


@settings(max_examples=14, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), near=st.booleans())
def test_an_accepted_design_builds_and_clears_and_a_refused_one_names_a_key(seed, near):
    rng = np.random.default_rng(seed)
    overrides = (acceptance.sample_near if near else acceptance.sample_single)(rng, BASE, FIELDS)
    verdict = acceptance.verdict(overrides)
    assert verdict["verdict"] in ("works", "refused"), (overrides, verdict)
    if verdict["verdict"] == "refused":
        section, _, key = verdict["key"].partition(".")
        assert section and key, verdict
