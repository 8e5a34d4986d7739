"""Read the rig recordings a case names.

A recordings file is CSV with a header, of one of three kinds, told apart by the header:

* binned velocities ``theta_deg,v_avg_mps,v_min_mps,v_max_mps,n`` (optionally
  ``v_std_mps``), the paper's Table 2; empty cells are allowed;
* a trajectory envelope ``x_m,z_lower_m,z_upper_m`` (zone ``trajectory``);
* raw particle tracks ``track_id,t_s,x_m,z_m``.

Malformed files raise :class:`~chutecli.errors.CaseError` naming the recordings file,
the row and column, and what was expected.  Lines starting with ``#`` are comments
(used to cite where the numbers come from).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Union

import numpy as np

from chutecli.errors import CaseError
from chutecli.spec.files import data_lines, read_text
from chutecli.spec.model import Case, Recording
from chutecli.tables import Envelope, Tracks, VelocityTable

BINNED = ("theta_deg", "v_avg_mps", "v_min_mps", "v_max_mps", "n")
BINNED_OPTIONAL = ("v_std_mps",)
ENVELOPE = ("x_m", "z_lower_m", "z_upper_m")
TRACKS = ("track_id", "t_s", "x_m", "z_m")

RecordingData = Union[VelocityTable, Envelope, Tracks]


@dataclass(frozen=True)
class LoadedRecording:
    """A recording as named in the case, with its parsed data."""

    index: int
    spec: Recording
    path: Path
    data: RecordingData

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


def read_recording_csv(path: str | Path, zone: str) -> RecordingData:
    """Parse one recordings CSV file into its table type."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise CaseError(path, "", "recordings file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseError(path, "", f"recordings file cannot be read ({exc})") from None
    numbered = data_lines("\n".join(lines))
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
    if kind == "binned":
        lo, hi, avg = data["v_min_mps"], data["v_max_mps"], data["v_avg_mps"]
        bad = np.flatnonzero((lo > avg + 1e-12) | (avg > hi + 1e-12))
        if bad.size:
            raise CaseError(path, f"data row {bad[0] + 1}", "expected v_min_mps <= v_avg_mps <= v_max_mps")
        return VelocityTable(
            zone, data["theta_deg"], avg, lo, hi, data.get("v_std_mps"), data["n"], source=str(path)
        )
    if kind == "envelope":
        bad = np.flatnonzero(data["z_lower_m"] > data["z_upper_m"])
        if bad.size:
            raise CaseError(path, f"data row {bad[0] + 1}", "expected z_lower_m <= z_upper_m")
        order = np.argsort(data["x_m"])
        return Envelope(data["x_m"][order], data["z_lower_m"][order], data["z_upper_m"][order], source=str(path))
    return Tracks(data["track_id"], data["t_s"], data["x_m"], data["z_m"], source=str(path))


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
        out.append(LoadedRecording(i, rec, path, read_recording_csv(path, rec.zone)))
    return out
