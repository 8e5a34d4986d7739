"""Read the rig recordings a case names.

A recordings file is CSV with a header, of one of three kinds, told apart by the header:

* binned velocities ``theta_deg,v_avg_mps,v_min_mps,v_max_mps,n`` (optionally
  ``v_std_mps``), the paper's Table 2; empty cells are allowed;
* a trajectory envelope ``x_m,z_lower_m,z_upper_m`` (zone ``trajectory``);
* raw particle tracks ``track_id,t_s,x_m,z_m``.

Malformed files raise :class:`~chutecli.errors.CaseError` naming the recordings file,
the row and column, and what was expected.  Lines starting with ``#`` are comments
(used to cite where the numbers come from); one of them may say how the recording was
taken, ``# method: {kind: tracked_particles, count_per_bin: 20}`` (a YAML mapping of
:data:`~chutecli.spec.model.RecordingMethod`), which the case file's ``recordings[].method``
overrides.

Rules for binned velocities, so that no bin counts for more or less than it measured:

* a bin with ``n = 0`` measured nothing: it is dropped, with a note (logged, and kept
  in :attr:`LoadedRecording.notes` for the report and the diagnosis);
* an angle given twice is refused (line of both), not merged: two rows of one bin
  would otherwise count twice, and no rule can tell which of them the rig meant;
* an angle outside the zone's arc is refused: no model has a speed there;
* a diagnosis needs at least :data:`MIN_DIAGNOSIS_BINS` usable bins per zone
  (:func:`check_diagnosable`): with fewer, a mismatch cannot be told from the rig's scatter.
"""

from __future__ import annotations

import csv
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Union

import numpy as np

from chutecli.errors import CaseError
from chutecli.spec.files import data_lines, read_text
from chutecli.spec.model import Case, GridEnvelope, RawTracks, Recording, RecordingMethod, TrackedParticles
from chutecli.tables import Envelope, Tracks, VelocityTable

BINNED = ("theta_deg", "v_avg_mps", "v_min_mps", "v_max_mps", "n")
BINNED_OPTIONAL = ("v_std_mps",)
ENVELOPE = ("x_m", "z_lower_m", "z_upper_m")
TRACKS = ("track_id", "t_s", "x_m", "z_m")

RecordingData = Union[VelocityTable, Envelope, Tracks]

#: Least number of usable bins (a finite mean speed from n > 0 or an unstated n) a zone
#: needs for ``chute diagnose``: a scan over fewer bins cannot locate anything.
MIN_DIAGNOSIS_BINS = 3

log = logging.getLogger("chutecli")


@dataclass(frozen=True)
class LoadedRecording:
    """A recording as named in the case, with its parsed data."""

    index: int
    spec: Recording
    path: Path
    data: RecordingData
    #: What the reader changed and why (dropped empty bins), for the report and the diagnosis.
    notes: tuple[str, ...] = ()
    #: How it was taken: the case's ``method``, else the file's ``# method:`` line, else the default.
    method: Optional[RecordingMethod] = None

    @property
    def zone(self) -> str:
        return self.spec.zone

    @property
    def label(self) -> str:
        return self.spec.label or self.path.stem


def _kind(header: list[str]) -> str | None:
    cols = set(header)
    if set(BINNED) <= cols and cols <= set(BINNED) | set(BINNED_OPTIONAL):
        return "binned"
    if cols == set(ENVELOPE):
        return "envelope"
    if cols == set(TRACKS):
        return "tracks"
    return None


def read_recording_csv(path: str | Path, zone: str, arc_deg: tuple[float, float] | None = None) -> RecordingData:
    """Parse one recordings CSV file into its table type (see :func:`read_recording`)."""
    return read_recording(path, zone, arc_deg)[0]


def read_recording(path: str | Path, zone: str,
                   arc_deg: tuple[float, float] | None = None) -> tuple[RecordingData, tuple[str, ...]]:
    """Parse one recordings CSV file into its table type, with notes on what was dropped.

    Parameters
    ----------
    path : the CSV file
    zone : ``hood``, ``spoon`` or ``trajectory``
    arc_deg : (lowest, highest) angle of the zone's arc [deg]; binned angles outside it are refused

    Raises
    ------
    CaseError
        Naming the file, the line (and column) and what was expected.
    """
    path = Path(path)
    numbered = data_lines(read_text(path))
    if not numbered:
        raise CaseError(path, "header", "empty file: expected a CSV header")
    header_line, header_text = numbered[0]
    header = [h.strip() for h in next(csv.reader([header_text]))]
    kind = _kind(header)
    if kind is None:
        raise CaseError(
            path,
            f"line {header_line} (header)",
            "expected the columns of binned velocities (" + ",".join(BINNED) + "), a trajectory envelope ("
            + ",".join(ENVELOPE) + ") or particle tracks (" + ",".join(TRACKS) + f"), got {','.join(header)}",
        )
    if kind == "envelope" and zone != "trajectory":
        raise CaseError(path, "header", f"a trajectory envelope belongs to zone 'trajectory', not {zone!r}")
    if kind == "binned" and zone == "trajectory":
        raise CaseError(path, "header", "binned velocities belong to zone 'hood' or 'spoon', not 'trajectory'")
    may_be_empty = kind == "binned"
    columns: dict[str, list[float]] = {h: [] for h in header}
    for line_no, text in numbered[1:]:
        cells = [c.strip() for c in next(csv.reader([text]))]
        if len(cells) != len(header):
            raise CaseError(path, f"line {line_no}", f"expected {len(header)} cells, got {len(cells)}")
        for name, cell in zip(header, cells):
            if cell in ("", "-") and may_be_empty and name != "theta_deg":
                columns[name].append(math.nan)
                continue
            try:
                value = float(cell)
            except ValueError:
                raise CaseError(path, f"line {line_no}, column {name}", f"expected a number, got {cell!r}") from None
            if not math.isfinite(value):
                raise CaseError(path, f"line {line_no}, column {name}", f"expected a finite number, got {cell!r}")
            if name.startswith("v_") and value < 0:
                raise CaseError(path, f"line {line_no}, column {name}", f"expected a speed >= 0, got {cell}")
            if name == "n" and (value < 0 or value != int(value)):
                raise CaseError(path, f"line {line_no}, column n", f"expected a whole count >= 0, got {cell}")
            columns[name].append(value)
    if not columns[header[0]]:
        raise CaseError(path, "", "no data rows after the header")
    data = {k: np.array(v, dtype=float) for k, v in columns.items()}
    line_of = [line_no for line_no, _ in numbered[1:]]
    if kind == "binned":
        return _binned(path, zone, data, line_of, arc_deg)
    if kind == "envelope":
        bad = np.flatnonzero(data["z_lower_m"] > data["z_upper_m"])
        if bad.size:
            raise CaseError(path, f"line {line_of[bad[0]]}", "expected z_lower_m <= z_upper_m")
        order = np.argsort(data["x_m"])
        return Envelope(data["x_m"][order], data["z_lower_m"][order], data["z_upper_m"][order], source=str(path)), ()
    return Tracks(data["track_id"], data["t_s"], data["x_m"], data["z_m"], source=str(path)), ()


def _binned(path: Path, zone: str, data: dict[str, np.ndarray], line_of: list[int],
            arc_deg: tuple[float, float] | None) -> tuple[VelocityTable, tuple[str, ...]]:
    """The binned-velocity rules of the module docstring, then the table."""
    lo, hi, avg, theta = data["v_min_mps"], data["v_max_mps"], data["v_avg_mps"], data["theta_deg"]
    bad = np.flatnonzero((lo > avg + 1e-12) | (avg > hi + 1e-12))
    if bad.size:
        raise CaseError(path, f"line {line_of[bad[0]]}", "expected v_min_mps <= v_avg_mps <= v_max_mps")
    first_line: dict[float, int] = {}
    for i, t in enumerate(theta):
        if t in first_line:
            raise CaseError(path, f"line {line_of[i]}, column theta_deg",
                            f"angle {t:g} deg is given again (first on line {first_line[t]}): "
                            "give each bin once")
        first_line[t] = line_of[i]
    if arc_deg is not None:
        a, b = arc_deg
        outside = np.flatnonzero((theta < a - 1e-9) | (theta > b + 1e-9))
        if outside.size:
            i = outside[0]
            raise CaseError(path, f"line {line_of[i]}, column theta_deg",
                            f"expected an angle on the {zone}'s arc ({a:g}..{b:g} deg), got {theta[i]:g}")
    empty = data["n"] == 0
    notes: tuple[str, ...] = ()
    if empty.any():
        angles = ", ".join(f"{t:g}" for t in theta[empty])
        notes = (f"{path.name}: {int(empty.sum())} bin(s) with n = 0 dropped (theta {angles} deg): "
                 "they measured nothing",)
        if empty.all():
            raise CaseError(path, "", "every bin has n = 0: the file holds no measurement")
        log.warning(notes[0])
    keep = ~empty
    std = data.get("v_std_mps")
    table = VelocityTable(zone, theta[keep], avg[keep], lo[keep], hi[keep], None if std is None else std[keep],
                          data["n"][keep], source=str(path))
    return table, notes


def _arc_range(case: Case, zone: str) -> tuple[float, float] | None:
    arc = getattr(case, zone, None) if zone in ("hood", "spoon") else None
    return None if arc is None else tuple(sorted((arc.theta_start_deg, arc.theta_end_deg)))


def usable_bins(data: RecordingData) -> int | None:
    """Bins (or envelope rows) that carry a measurement; ``None`` for raw tracks (binned later)."""
    if isinstance(data, VelocityTable):  # n = 0 bins are already dropped
        return int(np.count_nonzero(np.isfinite(data.v_avg_mps)))
    if isinstance(data, Envelope):
        return int(np.count_nonzero(np.isfinite(data.z_lower_m) & np.isfinite(data.z_upper_m)))
    return None


def check_diagnosable(recordings: list[LoadedRecording]) -> None:
    """Refuse, for ``chute diagnose``, a zone with fewer than :data:`MIN_DIAGNOSIS_BINS` usable bins.

    The bins of all recordings of a zone count together; raw tracks are binned by the
    diagnosis and not counted here.

    Raises
    ------
    CaseError
        Naming the zone's (first) recordings file.
    """
    by_zone: dict[str, list[LoadedRecording]] = {}
    for r in recordings:
        if usable_bins(r.data) is not None:
            by_zone.setdefault(r.zone, []).append(r)
    for zone, recs in by_zone.items():
        count = sum(usable_bins(r.data) for r in recs)
        if count < MIN_DIAGNOSIS_BINS:
            raise CaseError(recs[0].path, "", f"zone {zone}: {count} usable bin(s); a diagnosis needs at least "
                                              f"{MIN_DIAGNOSIS_BINS} per zone to tell a mismatch from the rig's scatter")


#: The method a recording of each table type is taken by when neither case nor file says.
DEFAULT_METHOD = {VelocityTable: TrackedParticles, Envelope: GridEnvelope, Tracks: RawTracks}


def header_method(path: Path, text: str) -> Optional[RecordingMethod]:
    """The ``# method: {...}`` comment line of a recordings file, validated; None without one."""
    import yaml
    from pydantic import TypeAdapter, ValidationError

    for line_no, line in enumerate(text.splitlines(), start=1):
        body = line.strip()
        if not body.startswith("#"):
            continue
        body = body.lstrip("#").strip()
        if not body.startswith("method:"):
            continue
        try:
            value = yaml.safe_load(body[len("method:"):])
            return TypeAdapter(RecordingMethod).validate_python(value)
        except (yaml.YAMLError, ValidationError) as exc:
            if isinstance(exc, ValidationError):
                err = exc.errors()[0]
                where = ".".join(str(p) for p in err["loc"][1:])  # the first is the method's kind
                why = f"{where}: {err['msg']}" if where else err["msg"]
            else:
                why = "not a YAML mapping"
            raise CaseError(path, f"line {line_no} (# method:)", f"expected a recording method mapping, {why}") from None
    return None


def recording_method(case: Case, index: int, path: Path, data: RecordingData) -> RecordingMethod:
    """How recording ``index`` was taken; a method that cannot have made its table is an error."""
    method = case.recordings[index].method or header_method(path, read_text(path))
    expected = DEFAULT_METHOD[type(data)]
    if method is None:
        return expected(kind=expected.model_fields["kind"].annotation.__args__[0])
    if not isinstance(method, expected):
        raise CaseError(case.source or "<case>", f"recordings[{index}].method.kind",
                        f"{path.name} holds a {type(data).__name__}, which a {method.kind!r} recording cannot make: "
                        f"expected {expected.model_fields['kind'].annotation.__args__[0]!r}")
    return method


def load_recordings(case: Case) -> list[LoadedRecording]:
    """Load every recording the case names, resolving paths against the case's folder."""
    base = Path(case.source).parent if case.source else Path.cwd()
    out = []
    for i, rec in enumerate(case.recordings):
        path = (base / rec.file) if not Path(rec.file).is_absolute() else Path(rec.file)
        if not path.is_file():
            raise CaseError(case.source or "<case>", f"recordings[{i}].file", f"file not found: {path}")
        if rec.zone in ("hood", "spoon") and getattr(case, rec.zone) is None:
            raise CaseError(case.source or "<case>", f"recordings[{i}].zone", f"the case has no {rec.zone}")
        data, notes = read_recording(path, rec.zone, _arc_range(case, rec.zone))
        out.append(LoadedRecording(i, rec, path, data, notes, recording_method(case, i, path, data)))
    return out
