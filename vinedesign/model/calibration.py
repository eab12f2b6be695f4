"""Calibrating the turn model against measured turns.

A measurement file is CSV (lines starting with ``#`` are comments) with a header row and one
row per measured turn:

=====================  ========  ==============================================================
column                 required  meaning
=====================  ========  ==============================================================
``sequence_id``        yes       the run the turn belongs to (any label)
``turn_index``         yes       position of the turn in its run: 1, 2, 3, ... (or 0, 1, 2, ...)
                                 without gaps, since a turn's streak depends on every turn
                                 before it
``side``               yes       ``L``/``R`` (or ``left``/``right``, any case)
``planar_angle_deg``   yes       the turn measured on the table, deg (positive: towards
                                 ``side``)
``fold_length_mm``     no        the fold measured on that wrinkle, mm; when given, that
                                 turn's nominal angle comes from it instead of from the design
``rotation_deg``       no        the support-arm rotation the wrinkle was commanded at (a
                                 variable-angle design, issue 22), deg; when given (and no fold),
                                 that turn's nominal angle is the design's at that rotation
                                 (:func:`vinedesign.model.angle.planar_at_rotation_deg`)
=====================  ========  ==============================================================

With measurements at several rotations the one fit covers the whole curve: the factor scales the
geometric turn at every rotation, and its standard error is the curve's (the spread is taken to
be the same at every rotation, an assumption: the paper measured one fold).

The fit (:func:`fit_turn_model`) is ordinary least squares of the model in
:mod:`vinedesign.model.turns`,

    angle_i = factor x nominal_i - streak_decrement x streak_i + e_i,

solved with ``scipy.linalg.lstsq``. ``spread`` is the residual standard deviation
``sqrt(RSS / (n - p))``; the parameter covariance is ``spread^2 (X^T X)^-1`` (standard
linear-regression theory, valid for independent normal errors of equal variance); the spread's
own standard error is ``spread / sqrt(2 (n - p))`` (large-sample approximation of the
chi-square distribution). When no turn follows a same-side turn the decrement cannot be
identified: it is fixed at 0 and the calibration says so.

The calibration file is JSON (:func:`write_calibration`, :func:`load_calibration`).
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from vinedesign.errors import InputError, Problem
from vinedesign.inputs import FileReadError, read_json, read_text
from vinedesign.limits import MAX_MEASUREMENT_ROWS, MAX_QUOTED_CHARS
from vinedesign.model.angle import planar_at_rotation_deg
from vinedesign.model.binding import TURN_MODEL_KEYS, bound_values
from vinedesign.model.turn import bend_angle_deg, planar_turn_angle_deg
from vinedesign.model.turns import parse_side, same_side_streaks
from vinedesign.output import write_file_atomic

REQUIRED_COLUMNS = ("sequence_id", "turn_index", "side", "planar_angle_deg")
OPTIONAL_COLUMNS = ("fold_length_mm", "rotation_deg")
CALIBRATION_FORMAT = "vinedesign-calibration"
CALIBRATION_VERSION = 1
#: At most this many problems are listed in one error message (the count says how many more).
MAX_LISTED_PROBLEMS = 20


class MeasurementError(InputError):
    """A measurement file is unusable; lists every problem with its line and column."""

    def __init__(self, problems: list[Problem], source: str | None = None):
        self.problems = list(problems)
        self.source = source
        where = f" {source}" if source else ""
        n = len(self.problems)
        lines = [f"invalid measurement file{where} ({n} problem{'s' if n != 1 else ''}):"]
        lines += [f"  - {p}" for p in self.problems[:MAX_LISTED_PROBLEMS]]
        if n > MAX_LISTED_PROBLEMS:
            lines.append(f"  ... and {n - MAX_LISTED_PROBLEMS} more")
        super().__init__("\n".join(lines))


class CalibrationFileError(InputError):
    """A calibration file cannot be read or lacks a value; names the file and the key."""


@dataclass(frozen=True)
class Measurements:
    """Measured turns, one entry per turn, sorted by sequence and turn index.

    ``fold_length_mm`` is NaN where the file gives none; ``streak`` is the number of turns
    immediately before each one on the same side; ``line`` is the file line of each turn.
    """

    sequence_id: tuple[str, ...]
    turn_index: np.ndarray
    side: tuple[str, ...]
    planar_angle_deg: np.ndarray
    fold_length_mm: np.ndarray
    streak: np.ndarray
    line: np.ndarray
    source: str | None = None
    rotation_deg: np.ndarray | None = None  # NaN where not given; None for a file without the column

    def __len__(self) -> int:
        return len(self.side)

    @property
    def n_sequences(self) -> int:
        return len(set(self.sequence_id))


def read_measurements(path: str | Path) -> Measurements:
    """Read and check a measurement CSV; raise :class:`MeasurementError` naming every bad line and column."""

    source = str(path)
    try:
        text = read_text(path, "MEASUREMENTS", "measurements", "a readable UTF-8 CSV file")
    except FileReadError as exc:
        raise MeasurementError([Problem("MEASUREMENTS", source, exc.reason, exc.valid)]) from None
    return parse_measurements(text, source)


def _cut(text: str, limit: int = MAX_QUOTED_CHARS) -> str:
    return text if len(text) <= limit else f"{text[:limit - 3]}... ({len(text):,} characters)"


def _not_a_measurement_file(text: str) -> str | None:
    """Why ``text`` is some other kind of file than a measurement CSV (a JSON document: a plan, a
    calibration, a map), or None. A CSV of turns starts with a comment or a header word."""
    head = text.lstrip()
    if not head or head[0] not in "{[":
        return None
    kind = "a JSON document"
    if head[0] == "{":
        probe = head[:4096]
        if '"steps"' in probe:
            kind = "a plan (JSON, as 'vinedesign plan --json' or plan.json holds)"
        elif '"vinedesign-calibration"' in probe or '"factor"' in probe:
            kind = "a calibration (JSON, as 'vinedesign calibrate' writes), not the measurements it was fitted to"
        elif '"FeatureCollection"' in probe or '"features"' in probe:
            kind = "a map (GeoJSON)"
        elif '"boxes"' in probe or '"meshes"' in probe:
            kind = "a 3D scene (JSON)"
    return f"is {kind}, not a CSV file of measured turns"


def parse_measurements(text: str, source: str | None = None) -> Measurements:
    """Parse measurement CSV text (see the module docstring for the columns)."""
    problems: list[Problem] = []
    rows: list[tuple[int, list[str]]] = []
    reader = csv.reader(io.StringIO(text))
    not_csv = _not_a_measurement_file(text)
    if not_csv:
        raise MeasurementError([Problem("MEASUREMENTS", source or "the text", not_csv,
                                        "a CSV file of measured turns: a header naming the columns "
                                        + ", ".join(REQUIRED_COLUMNS) + ", then one row per turn "
                                        "(studies/data/synthetic-turns.csv is a SYNTHETIC example)")], source)
    try:
        for cells in reader:
            if not cells or all(not c.strip() for c in cells) or cells[0].lstrip().startswith("#"):
                continue
            rows.append((reader.line_num, cells))
            if len(rows) > MAX_MEASUREMENT_ROWS + 1:  # the header and the limit's rows
                raise MeasurementError([Problem("MEASUREMENTS", source or "the text",
                                                f"has more than {MAX_MEASUREMENT_ROWS:,} measured turns (rows)",
                                                f"at most {MAX_MEASUREMENT_ROWS:,} rows after the header "
                                                "(vinedesign.limits.MAX_MEASUREMENT_ROWS)")], source)
    except csv.Error as exc:
        # e.g. a cell longer than csv.field_size_limit() (131072 characters), or a NUL byte
        raise MeasurementError([Problem(f"line {reader.line_num}", "", f"not readable as CSV ({exc})",
                                        "rows of comma-separated cells, each a short label or number")],
                               source) from None
    if not rows:
        raise MeasurementError([Problem("header", "", "the file has no header row",
                                        "a header naming the columns " + ", ".join(REQUIRED_COLUMNS))], source)
    header_line, header = rows[0]
    names = [h.strip().lower() for h in header]
    missing = [c for c in REQUIRED_COLUMNS if c not in names]
    if missing:
        raise MeasurementError([Problem(f"line {header_line} (header)", _cut(",".join(header)),
                                        "missing column" + ("s " if len(missing) > 1 else " ") + ", ".join(missing),
                                        "a header with the columns " + ", ".join(REQUIRED_COLUMNS)
                                        + " and optionally " + ", ".join(OPTIONAL_COLUMNS))], source)
    dupes = sorted({n for n in names if n and names.count(n) > 1})
    if dupes:
        raise MeasurementError([Problem(f"line {header_line} (header)", _cut(",".join(header)),
                                        "duplicate column " + ", ".join(dupes), "each column named once")], source)
    col = {n: i for i, n in enumerate(names)}
    if len(rows) == 1:
        raise MeasurementError([Problem(f"line {header_line}", _cut(",".join(header)), "the file has no measured turns",
                                        "one row per measured turn after the header")], source)

    parsed = []
    for lineno, cells in rows[1:]:
        def cell(name):
            i = col.get(name)
            return cells[i].strip() if i is not None and i < len(cells) else ""

        where = lambda name: f"line {lineno}, column {name}"  # noqa: E731
        ok = True
        seq = cell("sequence_id")
        if not seq:
            problems.append(Problem(where("sequence_id"), seq, "empty", "a label for the run"))
            ok = False
        idx_text = cell("turn_index")
        try:
            idx_f = float(idx_text)
            if not (math.isfinite(idx_f) and idx_f.is_integer() and idx_f >= 0):
                raise ValueError
            idx = int(idx_f)
        except ValueError:
            problems.append(Problem(where("turn_index"), idx_text, "not a whole number >= 0",
                                    "the turn's position in its run: 1, 2, 3, ..."))
            ok = False
        side_text = cell("side")
        side = parse_side(side_text)
        if side is None:
            problems.append(Problem(where("side"), side_text, "unknown side", "L, R, left or right"))
            ok = False
        ang_text = cell("planar_angle_deg")
        try:
            ang = float(ang_text)
            if not (math.isfinite(ang) and -180.0 < ang < 180.0):
                raise ValueError
        except ValueError:
            problems.append(Problem(where("planar_angle_deg"), ang_text, "not a number in (-180, 180)",
                                    "the measured turn on the table in degrees, e.g. 21.5"))
            ok = False
        fold = math.nan
        if "fold_length_mm" in col:
            fold_text = cell("fold_length_mm")
            if fold_text:
                try:
                    fold = float(fold_text)
                    if not (math.isfinite(fold) and fold > 0.0):
                        raise ValueError
                except ValueError:
                    problems.append(Problem(where("fold_length_mm"), fold_text, "not a number > 0",
                                            "the measured fold length in mm, or an empty cell"))
                    ok = False
        rot = math.nan
        if "rotation_deg" in col:
            rot_text = cell("rotation_deg")
            if rot_text:
                try:
                    rot = float(rot_text)
                    if not (math.isfinite(rot) and 0.0 < rot <= 90.0):
                        raise ValueError
                except ValueError:
                    problems.append(Problem(where("rotation_deg"), rot_text, "not a number in (0, 90]",
                                            "the commanded support-arm rotation in deg, or an empty cell"))
                    ok = False
        if ok:
            parsed.append((seq, idx, side, ang, fold, lineno, rot))

    by_seq: dict[str, list[tuple]] = {}
    for p in parsed:
        by_seq.setdefault(p[0], []).append(p)
    for seq, turns in by_seq.items():
        turns.sort(key=lambda t: (t[1], t[5]))
        expect = turns[0][1] if turns[0][1] in (0, 1) else 1
        for t in turns:
            if t[1] != expect:
                rule = (f"turn {t[1]} of sequence {seq!r} appears twice" if t[1] == expect - 1 else
                        f"sequence {seq!r} has no turn {expect}; a turn's streak depends on every turn before it")
                problems.append(Problem(f"line {t[5]}, column turn_index", t[1], rule,
                                        "indices 1, 2, 3, ... (or 0, 1, 2, ...), each once, without gaps"))
                break
            expect += 1
    if problems:
        raise MeasurementError(problems, source)

    ordered = [t for seq in by_seq for t in by_seq[seq]]
    streak = np.concatenate([same_side_streaks([t[2] for t in by_seq[s]]) for s in by_seq])
    return Measurements(
        sequence_id=tuple(t[0] for t in ordered),
        turn_index=np.array([t[1] for t in ordered], dtype=int),
        side=tuple(t[2] for t in ordered),
        planar_angle_deg=np.array([t[3] for t in ordered], dtype=float),
        fold_length_mm=np.array([t[4] for t in ordered], dtype=float),
        streak=streak,
        line=np.array([t[5] for t in ordered], dtype=int),
        source=source,
        rotation_deg=np.array([t[6] for t in ordered], dtype=float) if "rotation_deg" in col else None,
    )


@dataclass(frozen=True)
class Calibration:
    """Fitted turn-model parameters with their standard errors.

    ``factor`` is dimensionless; ``streak_decrement_deg`` is the loss per previous same-side
    turn (deg); ``spread_deg`` the turn-to-turn standard deviation (deg). ``*_std`` are standard
    errors (``streak_decrement_std_deg`` is None when the decrement was not identified).
    ``nominal_deg`` is the design's predicted planar turn angle the fit used for turns without
    a measured fold; ``design_hash`` identifies that design.
    """

    factor: float
    factor_std: float
    streak_decrement_deg: float
    streak_decrement_std_deg: float | None
    spread_deg: float
    spread_std_deg: float
    decrement_identified: bool
    n_turns: int
    n_sequences: int
    residual_rms_deg: float
    nominal_deg: float | None = None
    design_hash: str | None = None
    measurements: str | None = None
    covariance: tuple[tuple[float, float], tuple[float, float]] | None = None
    #: the values of the design keys the turn model reads (vinedesign.model.binding.TURN_MODEL_KEYS), by
    #: which ``config`` binds the calibration to the fold geometry rather than to the whole design
    design_keys: dict | None = field(default=None, hash=False)
    source: str | None = field(default=None, compare=False)

    def as_dict(self) -> dict:
        d = asdict(self)
        d.pop("source")
        if d["covariance"] is not None:
            d["covariance"] = [list(r) for r in d["covariance"]]
        return {"format": CALIBRATION_FORMAT, "version": CALIBRATION_VERSION, **d}


def fit_turn_model(angle_deg, nominal_deg, streak, *, design_hash=None, nominal_design_deg=None,
                   measurements=None, n_sequences=None) -> Calibration:
    """Least-squares fit of ``angle = factor x nominal - decrement x streak`` (deg) with standard errors.

    ``angle_deg``, ``nominal_deg`` and ``streak`` are arrays of one entry per measured turn.
    Raises :class:`InputError` when there are too few turns to estimate a spread.
    """
    y = np.asarray(angle_deg, dtype=float)
    nominal = np.broadcast_to(np.asarray(nominal_deg, dtype=float), y.shape)
    k = np.broadcast_to(np.asarray(streak, dtype=float), y.shape)
    identified = bool(np.any(k > 0))
    X = np.column_stack([nominal, -k]) if identified else nominal[:, None]
    p = X.shape[1]
    n = y.size
    if n <= p:
        raise InputError(f"calibration needs more measured turns than fitted parameters: {n} turn(s) for "
                         f"{p + 1} parameters (factor, {'streak decrement, ' if identified else ''}spread); "
                         f"measure at least {p + 1} turns")
    import scipy.linalg  # deferred: only a fit needs it, and scipy costs start-up time

    beta, _, rank, _ = scipy.linalg.lstsq(X, y)
    if rank < p:
        raise InputError("the measured turns cannot separate the factor from the streak decrement "
                         "(the design matrix is rank deficient); measure single turns as well as streaks")
    resid = y - X @ beta
    dof = n - p
    spread = float(math.sqrt(float(resid @ resid) / dof))
    cov = spread**2 * np.linalg.inv(X.T @ X)
    if identified:
        factor, decrement = float(beta[0]), float(beta[1])
        factor_std, dec_std = float(math.sqrt(cov[0, 0])), float(math.sqrt(cov[1, 1]))
        cov2 = ((float(cov[0, 0]), float(cov[0, 1])), (float(cov[1, 0]), float(cov[1, 1])))
    else:
        factor, decrement = float(beta[0]), 0.0
        factor_std, dec_std = float(math.sqrt(cov[0, 0])), None
        cov2 = ((float(cov[0, 0]), 0.0), (0.0, 0.0))
    return Calibration(
        factor=factor, factor_std=factor_std,
        streak_decrement_deg=decrement, streak_decrement_std_deg=dec_std,
        spread_deg=spread, spread_std_deg=spread / math.sqrt(2.0 * dof),
        decrement_identified=identified, n_turns=int(n),
        n_sequences=int(n_sequences) if n_sequences is not None else 0,
        residual_rms_deg=float(math.sqrt(float(resid @ resid) / n)),
        nominal_deg=None if nominal_design_deg is None else float(nominal_design_deg),
        design_hash=design_hash, measurements=measurements, covariance=cov2,
    )


def calibrate(measurements: Measurements, design, nominal_design_deg: float) -> Calibration:
    """Fit the turn model of ``design`` (a validated :class:`~vinedesign.design.Design`) to measured turns.

    A turn's nominal angle is the design's predicted planar turn angle ``nominal_design_deg``
    (its device's, :attr:`vinedesign.device.Device.nominal_planar_turn_deg`), or, where the file
    gives a fold length, the planar angle of that fold through the same bend and projection
    equations (:mod:`vinedesign.model.turn`).
    """
    nominal_design = float(nominal_design_deg)
    limit = largest_planar_turn_deg(design)
    check_physical(measurements, limit)
    fold = measurements.fold_length_mm
    from_fold = planar_turn_angle_deg(bend_angle_deg(np.where(np.isnan(fold), 1.0, fold),
                                                     design.tube.flat_width_mm),
                                      design.tape.angle_deg, design.model.planar_projection)
    nominal = np.where(np.isnan(fold), nominal_design, from_fold)
    rot = measurements.rotation_deg
    if rot is not None:
        given = ~np.isnan(rot) & np.isnan(fold)
        nominal = np.where(given, planar_at_rotation_deg(design, np.where(given, rot, 1.0)), nominal)
    cal = fit_turn_model(measurements.planar_angle_deg, nominal, measurements.streak,
                         design_hash=design.hash, nominal_design_deg=nominal_design,
                         measurements=measurements.source, n_sequences=measurements.n_sequences)
    check_fit(cal, limit)
    return replace(cal, design_keys=bound_values(design, TURN_MODEL_KEYS))


#: A fitted factor must exceed this many standard errors above zero to count as a measured turn.
FACTOR_MIN_STD = 2.0


def largest_planar_turn_deg(design) -> float:
    """The largest turn on the table one wrinkle of ``design`` can make (deg).

    The fold is shorter than half the flat width (:func:`vinedesign.model.fold.max_fold_length_mm`),
    where the bend ``theta = D pi / L`` reaches 90 deg; that bend's planar projection is the
    limit: ``90 cos(phi)`` (63.6 deg at phi = 45 deg) for the paper's projection, 90 deg for the
    exact one.
    """
    return float(planar_turn_angle_deg(90.0, design.tape.angle_deg, design.model.planar_projection))


def check_physical(m: Measurements, limit_deg: float) -> None:
    """Refuse measured turns no wrinkle can make, naming the lines, with the reason.

    * a side whose median turn is negative: ``planar_angle_deg`` is measured towards ``side``,
      and a wrinkle turns the tube towards its own side, so a side of negative turns is a sign
      error (right turns written as negative angles fit a factor near 0 and a turn of a
      fraction of a degree);
    * a turn larger than ``limit_deg`` (:func:`largest_planar_turn_deg`): the fold cannot make it
      (near-179 deg turns fitted a 181.6 deg turn).
    """
    problems: list[Problem] = []
    ang = m.planar_angle_deg
    for side, word in (("left", "left"), ("right", "right")):
        sel = np.array([s == side for s in m.side], dtype=bool)
        if sel.any() and float(np.median(ang[sel])) < 0.0:
            lines = ", ".join(str(x) for x in m.line[sel][:5]) + (", ..." if sel.sum() > 5 else "")
            problems.append(Problem(f"lines {lines}, column planar_angle_deg", f"median {np.median(ang[sel]):.2f} deg "
                                    f"over {int(sel.sum())} {word} turns",
                                    f"the {word} turns are negative: a wrinkle turns the tube towards its own side and "
                                    "planar_angle_deg is measured towards side, so this reads as a sign error",
                                    f"{word} turns written as positive angles"))
    for i in np.flatnonzero(np.abs(ang) > limit_deg):
        problems.append(Problem(f"line {int(m.line[i])}, column planar_angle_deg", float(ang[i]),
                                f"larger than any turn one wrinkle makes: a fold shorter than half the flat width "
                                f"bends the tube less than 90 deg, at most {limit_deg:.1f} deg on the table",
                                f"a turn of magnitude below {limit_deg:.1f} deg"))
    if problems:
        raise MeasurementError(problems, m.source)


def check_fit(cal: Calibration, limit_deg: float) -> None:
    """Refuse a fit that cannot be physical: a factor not clearly above 0, or a turn beyond the fold's limit."""
    what = f"the fit to {cal.measurements}" if cal.measurements else "the fit"
    if not cal.factor > FACTOR_MIN_STD * cal.factor_std or not cal.factor > 0.0:
        raise InputError(f"{what} gives factor {cal.factor:.4g} +/- {cal.factor_std:.2g}: not clearly above 0 "
                         f"(at least {FACTOR_MIN_STD:g} standard errors), so the measured turns show no turn; a "
                         "wrinkle always turns the tube towards its side; valid: measurements of real turns, "
                         "written as positive angles towards their side")
    if cal.nominal_deg is not None and cal.factor * cal.nominal_deg > limit_deg:
        raise InputError(f"{what} gives a turn of {cal.factor * cal.nominal_deg:.1f} deg (factor {cal.factor:.4g} x "
                         f"nominal {cal.nominal_deg:.2f} deg): more than one wrinkle can turn ({limit_deg:.1f} deg, a "
                         "fold of half the flat width); valid: measured turns of this design")


def write_calibration(calibration: Calibration, path: str | Path) -> None:
    """Write a calibration as JSON (``format``, ``version`` and every :class:`Calibration` field)."""

    write_file_atomic(path, (json.dumps(calibration.as_dict(), indent=2) + "\n").encode("utf-8"), "--out")


def load_calibration(path: str | Path) -> Calibration:
    """Read a calibration file written by ``vinedesign calibrate``; raise :class:`CalibrationFileError` if unusable."""

    source = str(path)
    try:
        raw = read_json(path, "calibration file", "calibration", "a file written by 'vinedesign calibrate'")
    except FileReadError as exc:
        if exc.reason == "the file does not exist":
            raise CalibrationFileError(f"calibration file {source} does not exist; "
                                       "make one with 'vinedesign calibrate MEASUREMENTS.csv --out FILE'") from None
        raise CalibrationFileError(str(exc)) from None
    if not isinstance(raw, dict) or raw.get("format") != CALIBRATION_FORMAT:
        raise CalibrationFileError(f"calibration file {source}: 'format' must be {CALIBRATION_FORMAT!r}; "
                                   "valid: a file written by 'vinedesign calibrate'")
    if raw.get("version") != CALIBRATION_VERSION:
        raise CalibrationFileError(f"calibration file {source}: version {raw.get('version')!r} is not supported; "
                                   f"valid: {CALIBRATION_VERSION}")

    def num(key, lo=-math.inf, optional=False):
        v = raw.get(key)
        if v is None and optional:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < lo:
            raise CalibrationFileError(f"calibration file {source}: {key} = {v!r} must be a finite number"
                                       + (f" >= {lo:g}" if lo > -math.inf else ""))
        return float(v)

    cov = raw.get("covariance")
    try:
        cov_t = None if cov is None else tuple(tuple(float(x) for x in row) for row in cov)
        if cov_t is not None and (len(cov_t) != 2 or any(len(r) != 2 for r in cov_t)):
            raise ValueError
    except (TypeError, ValueError):
        raise CalibrationFileError(f"calibration file {source}: covariance = {cov!r} must be a 2 x 2 list") from None
    return Calibration(
        factor=_positive(num("factor", 0.0), "factor", source), factor_std=num("factor_std", 0.0),
        streak_decrement_deg=num("streak_decrement_deg"),
        streak_decrement_std_deg=num("streak_decrement_std_deg", 0.0, optional=True),
        spread_deg=num("spread_deg", 0.0), spread_std_deg=num("spread_std_deg", 0.0),
        decrement_identified=bool(raw.get("decrement_identified", True)),
        n_turns=int(num("n_turns", 0)), n_sequences=int(num("n_sequences", 0)),
        residual_rms_deg=num("residual_rms_deg", 0.0),
        nominal_deg=num("nominal_deg", optional=True),
        design_hash=raw.get("design_hash"), measurements=raw.get("measurements"),
        covariance=cov_t, source=source,
        design_keys=raw.get("design_keys") if isinstance(raw.get("design_keys"), dict) else None,
    )


def _positive(v: float, key: str, source: str) -> float:
    if not v > 0.0:
        raise CalibrationFileError(f"calibration file {source}: {key} = {v!r} must be > 0 (a factor of 0 predicts "
                                   "no turn at all); valid: a file written by 'vinedesign calibrate'")
    return v
