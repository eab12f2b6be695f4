"""``--geometry``: parts built and assemblies checked in worker processes, locally and on Dask."""

from __future__ import annotations

import csv
import importlib.util
import math

import pytest
from conftest import REFERENCE

from vinedesign.cli import main
from vinedesign.device import load_design
from vinedesign.sweep import make_grid, run_sweep

#: Coarse facets (the rules allow up to a quarter of the motor shaft radius): a build in about 0.5 s.
COARSE = ["print_fit.chord_error_mm=0.35"]
HAS_ASSEMBLY = importlib.util.find_spec("vinedesign.assembly") is not None


def read_rows(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def coarse():
    return load_design(REFERENCE, COARSE)


def test_geometry_sweep_builds_valid_rows_only(tmp_path, coarse):
    # rotation 95 is out of range: recorded, not built
    grid = make_grid(["wrinkle_inducer.rotation_deg=12,15,95"])
    result = run_sweep(coarse, grid, tmp_path, geometry=True, workers=2, progress=False)
    rows = read_rows(result.csv_path)
    assert result.n_built == 2
    assert rows[2]["valid"] == "false" and rows[2]["geometry.ok"] == "" and rows[2]["geometry.parts"] == "0"
    for row in rows[:2]:
        assert row["geometry.parts"] != "0" and float(row["geometry.build_s"]) > 0
        if HAS_ASSEMBLY:
            assert row["assembly.ok"] in ("true", "false")
            # the posed mesh's support-arm tip is the model's tip lift
            assert abs(float(row["assembly.tip_lift_error_mm"])) < 0.05
            assert math.isfinite(float(row["assembly.min_gap_mm"]))
        ok = row["geometry.ok"] == "true"
        assert (row["feasible"] == "true") <= ok
        assert ok or row["reason"].startswith("geometry: ") or "geometry: " in row["reason"]
    assert any(p.name == "geometry.build_s.png" for p in result.plots)


def test_a_failing_build_is_recorded_not_raised(tmp_path, coarse, monkeypatch):
    import vinedesign.sweep.geometry as sweep_geometry
    from vinedesign.errors import GeometryError

    def failing(design, *a, **k):
        if design.wrinkle_inducer.rotation_deg > 14.0:
            raise GeometryError("side_gear", "boolean cut", "empty result", "try fewer teeth")
        raise ZeroDivisionError("kernel bug")

    # worker processes are forked, so they see the patched build
    monkeypatch.setattr(sweep_geometry, "build_parts", failing)
    grid = make_grid(["wrinkle_inducer.rotation_deg=12,15"])
    result = run_sweep(coarse, grid, tmp_path, geometry=True, workers=1, progress=False, plots=False)
    rows = read_rows(result.csv_path)
    assert rows[0]["geometry.ok"] == "false" and "ZeroDivisionError: kernel bug" in rows[0]["geometry.reason"]
    assert "geometry of part 'side_gear' failed at step 'boolean cut'" in rows[1]["geometry.reason"]
    assert all(r["feasible"] == "false" and r["reason"].startswith("geometry: ") for r in rows)


def test_dask_scheduler_runs_the_builds(tmp_path, capsys):
    if importlib.util.find_spec("distributed") is None:
        pytest.skip("dask.distributed is not installed (pip install 'vinedesign[sweep]')")
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp",
                      dashboard_address=None) as cluster:
        rc = main(["sweep", str(REFERENCE), *sum((["--set", s] for s in COARSE), []),
                   "--vary", "wrinkle_inducer.rotation_deg=12,15", "--geometry", "--no-plots", "--no-progress",
                   "--scheduler", cluster.scheduler_address, "--out", str(tmp_path)])
    assert rc == 0, capsys.readouterr().err
    rows = read_rows(tmp_path / "results.csv")
    assert [r["geometry.parts"] != "0" for r in rows] == [True, True]
    assert "2 built" in capsys.readouterr().out


def test_unreachable_scheduler_is_an_input_error(tmp_path, capsys, monkeypatch):
    if importlib.util.find_spec("distributed") is None:
        pytest.skip("dask.distributed is not installed (pip install 'vinedesign[sweep]')")
    import vinedesign.sweep.geometry as geo

    monkeypatch.setattr(geo, "CONNECT_TIMEOUT_S", 1.0)
    rc = main(["sweep", str(REFERENCE), "--vary", "wrinkle_inducer.rotation_deg=15", "--geometry", "--no-plots",
               "--no-progress", "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "cannot connect to the Dask scheduler" in err and "Traceback" not in err
