"""docs/web.md's figures that the tool can check: how many parts a change rebuilds (the page's
part cache, vinedesign/web/engine.py). The latency figures are measured by
benchmarks/bench_web.py, never by a timed test."""

from __future__ import annotations

import re
from pathlib import Path

from vinedesign.parts import PARTS
from vinedesign.web import engine

DOC = Path(__file__).resolve().parents[1] / "docs" / "web.md"


def test_the_rebuild_counts_docs_web_md_states(reference):
    text = " ".join(DOC.read_text().split())
    wall = int(re.search(r"`frame\.wall_mm` (\d+) parts", text).group(1))
    fit, of = map(int, re.search(r"`print_fit\.clearance_mm` (\d+) of (\d+)", text).groups())
    assert "rotation poses the arms and rebuilds nothing" in text
    assert "`support_arm_length_mm` rebuilds the support arm" in text
    cache = engine.PartCache()
    cache.build(reference)
    built = lambda key, value: cache.build(reference.with_values({key: value}))[1]  # noqa: E731
    assert built("wrinkle_inducer.rotation_deg", reference.wrinkle_inducer.rotation_deg + 2) == []
    assert built("wrinkle_inducer.support_arm_length_mm", 72.0) == ["support_arm"]
    assert len(built("frame.wall_mm", reference.frame.wall_mm + 0.5)) == wall
    assert (len(built("print_fit.clearance_mm", reference.print_fit.clearance_mm + 0.05)), len(PARTS)) == (fit, of)
