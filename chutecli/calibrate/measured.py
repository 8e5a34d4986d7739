"""Read a bench test's measured quantities: CSV or YAML, with their uncertainties.

CSV (``#`` lines are comments)::

    quantity,value,uncertainty
    heap_diameter_m,0.212,0.005

YAML: a mapping of quantity to ``{value, uncertainty}``, or a list of
``{quantity, value, uncertainty}`` mappings (optionally under a ``measured:`` key;
other top-level keys such as ``source:`` or ``note:`` are kept as notes).

Every problem is a :class:`~chutecli.errors.CaseError` naming the file and the row or
key, in one line: an unknown quantity (per test), a missing or non-positive value or
uncertainty, a repeated quantity, an empty file.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from chutecli.calibrate.measure import QUANTITIES
from chutecli.errors import CaseError
from chutecli.spec.loader import data_lines, read_text, read_yaml

COLUMNS = ("quantity", "value", "uncertainty")


@dataclass(frozen=True)
class Measured:
    """One measured quantity [SI, the unit in its name]."""

    quantity: str
    value: float
    uncertainty: float


@dataclass(frozen=True)
class MeasuredSet:
    source: str
    items: dict[str, Measured]
    notes: dict[str, Any]

    def __getitem__(self, quantity: str) -> Measured:
        return self.items[quantity]

    def __iter__(self):
        return iter(self.items.values())

    def __len__(self) -> int:
        return len(self.items)


def _number(source: str, where: str, name: str, raw: Any) -> float:
    if raw is None or (isinstance(raw, str) and not raw.strip()):
        raise CaseError(source, where, f"missing {name}")
    if isinstance(raw, bool):
        raise CaseError(source, where, f"expected a number for {name}, got {raw!r}")
    try:
        v = float(raw)
    except (TypeError, ValueError):
        raise CaseError(source, where, f"expected a number for {name}, got {raw!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise CaseError(source, where, f"expected {name} > 0, got {raw!r}")
    return v


def _add(items: dict[str, Measured], source: str, where: str, test: str, quantity: Any, value: Any,
         uncertainty: Any) -> None:
    known = QUANTITIES[test]
    if not isinstance(quantity, str) or not quantity.strip():
        raise CaseError(source, where, "missing quantity")
    quantity = quantity.strip()
    if quantity not in known:
        raise CaseError(source, where, f"unknown quantity {quantity!r} for the {test} test (expected one of {', '.join(known)})")
    if quantity in items:
        raise CaseError(source, where, f"quantity {quantity!r} given twice")
    items[quantity] = Measured(quantity, _number(source, where, "value", value),
                               _number(source, where, "uncertainty", uncertainty))


def _read_csv(path: Path, test: str) -> MeasuredSet:
    source = str(path)
    lines = data_lines(read_text(path))
    if not lines:
        raise CaseError(source, "", "no header line (expected quantity,value,uncertainty)")
    header_no, header = lines[0]
    names = [c.strip() for c in next(csv.reader(io.StringIO(header)))]
    if names != list(COLUMNS):
        raise CaseError(source, f"line {header_no}", f"expected the header quantity,value,uncertainty, got {header.strip()!r}")
    items: dict[str, Measured] = {}
    for no, line in lines[1:]:
        cells = [c.strip() for c in next(csv.reader(io.StringIO(line)))]
        if len(cells) != 3:
            raise CaseError(source, f"line {no}", f"expected 3 cells (quantity,value,uncertainty), got {len(cells)}")
        _add(items, source, f"line {no}", test, *cells)
    if not items:
        raise CaseError(source, "", "no measured quantity")
    return MeasuredSet(source, items, {})


def _read_yaml(path: Path, test: str) -> MeasuredSet:
    source = str(path)
    data = read_yaml(path)
    notes: dict[str, Any] = {}
    if isinstance(data, dict) and "measured" in data:
        notes = {k: v for k, v in data.items() if k != "measured"}
        data = data["measured"]
    items: dict[str, Measured] = {}
    if isinstance(data, dict):
        for quantity, entry in data.items():
            if quantity in ("source", "note", "notes"):
                notes[quantity] = entry
                continue
            if not isinstance(entry, dict):
                raise CaseError(source, str(quantity), "expected a mapping {value: ..., uncertainty: ...}")
            extra = set(entry) - {"value", "uncertainty", "note"}
            if extra:
                raise CaseError(source, f"{quantity}.{sorted(extra)[0]}", "unknown key (expected value, uncertainty, note)")
            _add(items, source, str(quantity), test, quantity, entry.get("value"), entry.get("uncertainty"))
    elif isinstance(data, list):
        for i, entry in enumerate(data):
            if not isinstance(entry, dict):
                raise CaseError(source, f"[{i}]", "expected a mapping {quantity, value, uncertainty}")
            extra = set(entry) - set(COLUMNS) - {"note"}
            if extra:
                raise CaseError(source, f"[{i}].{sorted(extra)[0]}", "unknown key (expected quantity, value, uncertainty)")
            _add(items, source, f"[{i}]", test, entry.get("quantity"), entry.get("value"), entry.get("uncertainty"))
    else:
        raise CaseError(source, "", "expected a mapping of quantities or a list of {quantity, value, uncertainty}")
    if not items:
        raise CaseError(source, "", "no measured quantity")
    return MeasuredSet(source, items, notes)


def load_measured(path: str | Path, test: str) -> MeasuredSet:
    """The measured quantities of a ``slump`` or ``hopper`` test from a CSV or YAML file."""
    path = Path(path)
    if test not in QUANTITIES:
        raise ValueError(f"unknown bench test {test!r}")
    if path.suffix.lower() in (".yaml", ".yml"):
        return _read_yaml(path, test)
    if path.suffix.lower() == ".csv":
        return _read_csv(path, test)
    raise CaseError(str(path), "", "expected a .csv or .yaml measured file")


#: The smallest uncertainty given to an angle of repose from edge points [deg]: the fit's
#: standard error of a clean, symmetric profile can be far below what the heap's own
#: irregularity allows (stated, not measured).
PROFILE_ANGLE_FLOOR_DEG = 0.5
PROFILE_COLUMNS = ("x_m", "z_m")


def load_profile(path: str | Path) -> tuple[float, float, int]:
    """A heap's side-image edge points (CSV ``x_m,z_m``: from the heap's axis, above the
    belt [m]; ``#`` comments) as an angle of repose [deg], its uncertainty [deg] and the
    number of points.

    The angle is :func:`chutecli.calibrate.measure.angle_of_repose` of the points - the
    same fit chute makes on its own runs' profiles; the uncertainty its standard error,
    at least :data:`PROFILE_ANGLE_FLOOR_DEG`.  A bad file is a CaseError naming it and
    the line.
    """
    from chutecli.calibrate.measure import angle_of_repose

    path = Path(path)
    source = str(path)
    if path.suffix.lower() != ".csv":
        raise CaseError(source, "", "expected a .csv file of side-image edge points (x_m,z_m)")
    lines = data_lines(read_text(path))
    if not lines:
        raise CaseError(source, "", "no header line (expected x_m,z_m)")
    header_no, header = lines[0]
    if [c.strip() for c in header.split(",")] != list(PROFILE_COLUMNS):
        raise CaseError(source, f"line {header_no}", f"expected the header x_m,z_m, got {header.strip()!r}")
    xs, zs = [], []
    for no, line in lines[1:]:
        cells = [c.strip() for c in line.split(",")]
        if len(cells) != 2:
            raise CaseError(source, f"line {no}", f"expected 2 cells (x_m,z_m), got {len(cells)}")
        try:
            x, z = float(cells[0]), float(cells[1])
        except ValueError:
            raise CaseError(source, f"line {no}", f"expected two numbers, got {line.strip()!r}") from None
        if not (math.isfinite(x) and math.isfinite(z)) or z < 0:
            raise CaseError(source, f"line {no}", f"expected finite x_m and z_m >= 0, got {line.strip()!r}")
        xs.append(x)
        zs.append(z)
    angle, error = angle_of_repose(xs, zs)
    if not math.isfinite(angle):
        raise CaseError(source, "", f"{len(xs)} edge points give no angle of repose (too few points on the flank, "
                                    "or a flank that does not fall outwards)")
    return angle, max(error, PROFILE_ANGLE_FLOOR_DEG), len(xs)


def with_profile(measured: MeasuredSet, path: str | Path) -> MeasuredSet:
    """``measured`` with the angle of repose of the side-image edge points in ``path``."""
    if "angle_of_repose_deg" in measured.items:
        raise CaseError(str(path), "", f"angle_of_repose_deg is given in {measured.source} already")
    angle, error, n = load_profile(path)
    items = {**measured.items, "angle_of_repose_deg": Measured("angle_of_repose_deg", angle, error)}
    notes = {**measured.notes, "profile": f"{path}: {n} edge points, angle of repose {angle:.3g} ± {error:.2g} deg"}
    return MeasuredSet(measured.source, items, notes)


def write_profile_csv(result, path: str | Path, *, command: str = "") -> Path:
    """A bench run's side profile (``heap_profile.csv``'s points) as the edge-point file
    ``chute calibrate --profile`` reads, headed as a simulation."""
    from chutecli.io import write_text

    lines = [
        "# SIMULATED side-image edge points, not a photograph: the heap of the DEM run in",
        f"# {result.directory}" + (f" ({command})" if command else ""),
        "# x_m from the heap's axis, z_m above the belt: the top of the silhouette seen along y",
        ",".join(PROFILE_COLUMNS),
    ]
    lines += [f"{x:.6g},{z:.6g}" for x, z in zip(result.profile["x_m"], result.profile["z_m"])]
    return write_text(Path(path), "\n".join(lines) + "\n")


#: Uncertainties written with a simulated "measurement" (``chute bench --measured-out``):
#: what a rig with a side camera resolves, stated, not measured - a heap's edge to
#: about one pellet, its top to about half of one, a time to about two video frames at
#: 25 fps; the spread radius (a top view, pellets counted outside a circle) to about half
#: a pellet, as each pellet's centre is placed on the photograph.
DEFAULT_UNCERTAINTY = {"heap_diameter_m": 0.005, "heap_height_m": 0.0025, "heap_time_s": 0.08, "discharge_time_s": 0.08,
                       "angle_of_repose_deg": 1.0, "spread_radius_m": 0.0025}


def write_measured_csv(result, path: str | Path, *, command: str = "", leave_out: tuple[str, ...] = ()) -> Path:
    """Write a bench run's measured quantities as a measured file ``chute calibrate`` reads.

    The header says it is a simulation, with the run and the command that made it; the
    uncertainties are :data:`DEFAULT_UNCERTAINTY` (stated, not measured).
    """
    path = Path(path)
    lines = [
        "# SIMULATED quantities, not a rig measurement: written by chute bench from the DEM run in",
        f"# {result.directory}" + (f" ({command})" if command else ""),
        "# uncertainties: chute's stated resolution of a side- and top-camera measurement (not measured)",
        "quantity,value,uncertainty",
    ]
    for q, v in result.quantities.items():
        if q not in leave_out and v is not None and math.isfinite(v):
            lines.append(f"{q},{v:.6g},{DEFAULT_UNCERTAINTY[q]:g}")
    from chutecli.io import write_text

    return write_text(path, "\n".join(lines) + "\n")
