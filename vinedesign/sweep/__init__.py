"""Design sweeps: every combination of varied design keys, predicted, checked and optionally built.

* :mod:`~vinedesign.sweep.grid`: ``--vary`` parsing into axes and the grid;
* :mod:`~vinedesign.sweep.validity`: vectorised rule masks and per-row reasons;
* :mod:`~vinedesign.sweep.evaluate`: one vectorised call per chunk of rows;
* :mod:`~vinedesign.sweep.geometry`: builds and assembly checks in worker processes or on Dask;
* :mod:`~vinedesign.sweep.output`, :mod:`~vinedesign.sweep.plots`: results.csv, sweep.json, PNGs;
* :mod:`~vinedesign.sweep.run`: :func:`run_sweep`, the whole sweep; :mod:`~vinedesign.sweep.command`: the CLI.

See docs/sweeps.md.
"""

from vinedesign.sweep.grid import Axis, Grid, make_grid, parse_vary
from vinedesign.sweep.run import SweepResult, run_sweep

__all__ = ["Axis", "Grid", "SweepResult", "make_grid", "parse_vary", "run_sweep"]
