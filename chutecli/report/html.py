"""The comparison report: one self-contained HTML file, with its plots, tables and numbers.

``DIR/report.html`` carries everything inline (plots as base64 PNG, CSS, a tiny script),
so it opens offline and can be mailed as one file.  Next to it: every plot as PNG, every
table as CSV and ``summary.json`` with every number in the tables.

All text that comes from case files and recordings is escaped: the HTML is rendered by
a Jinja environment of its own with ``autoescape=True`` (the LIGGGHTS deck's environment
must not escape, this one must).
"""

from __future__ import annotations

import base64
import io
import math
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Optional

import jinja2
import numpy as np
import pandas as pd

from chutecli.analysis.comparison import ERROR_COLUMNS, RANGE_TO_STD, OperatingPointComparison
from chutecli.report.outputs import atomic_write, write_csv, write_json
from chutecli.tables import Envelope, VelocityTable

TEMPLATE = "report.html.j2"
INPUT_SECTIONS = ("material", "liners", "feed_conveyor", "hood", "spoon", "receiving_conveyor", "chute_flow")


# ------------------------------------------------------------------ plots
def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def plot_geometry(op: OperatingPointComparison) -> bytes:
    """The transfer with the stream: trajectory methods, Roberts' stream, DEM particles, envelopes."""
    import matplotlib.pyplot as plt

    from chutecli.report.plots import draw_transfer, finish_transfer_axes

    case = op.case
    fig, ax = plt.subplots(figsize=(9, 7))
    draw_transfer(ax, case)
    cmap = plt.get_cmap("tab10")
    for i, res in enumerate(r for r in op.study.methods.values() if r.applicable):
        for stream, style in (("lower", "-"), ("upper", "--")):
            if stream in res.paths:
                x, z = res.paths[stream]
                ax.plot(x, z, style, color=cmap(i % 10), lw=0.9, label=f"{res.label} ({stream})" if stream == "lower" else None)
    if op.flows:
        f = op.default_flow
        for k, path in enumerate(p for p in (f.discharge, f.free_fall, f.landing) if p is not None):
            ax.plot(path.x_m, path.z_m, color="k", lw=2, label="Roberts stream (centroid)" if k == 0 else None)
    if op.particles is not None:
        x, z, src = op.particles
        ax.scatter(x, z, s=2, color="tab:cyan", alpha=0.5, label=f"DEM particles ({src})", zorder=3)
    for rec in op.recorded:
        if isinstance(rec.data, Envelope):
            ax.fill_between(rec.data.x_m, rec.data.z_lower_m, rec.data.z_upper_m, color="k", alpha=0.2,
                            label=f"recorded envelope: {rec.label}")
    if op.dem is not None and op.dem.envelope is not None:
        e = op.dem.envelope
        ax.plot(e.x_m, e.z_lower_m, ":", color="tab:blue", lw=1.5, label="DEM envelope")
        ax.plot(e.x_m, e.z_upper_m, ":", color="tab:blue", lw=1.5)
    finish_transfer_axes(fig, ax, case, "dashed: upper streams")
    return _png(fig)


def _zones_to_plot(op: OperatingPointComparison) -> list[str]:
    zones = []
    for zone in ("hood", "spoon"):
        has_rec = any(r.zone == zone and isinstance(r.data, VelocityTable) for r in op.recorded)
        has_dem = op.dem is not None and zone in op.dem.tables and bool((op.dem.tables[zone].n > 0).any())
        if has_rec or has_dem:
            zones.append(zone)
    return zones


def plot_zone(op: OperatingPointComparison, zone: str) -> bytes:
    """Speed against θ in one zone: recordings (average, min–max errorbars) and every method."""
    import matplotlib.pyplot as plt

    from chutecli.report.plots import draw_recorded_speeds, finish_speed_axes

    fig, ax = plt.subplots(figsize=(8, 5))
    cmap = plt.get_cmap("tab10")
    for i, (label, flow) in enumerate(op.flows.items()):
        z = next((z for z in flow.zones if z.zone == zone), None)
        if z is not None:
            ax.plot(*z.curve(), color=cmap(i % 10), lw=2, label=label)
    if op.dem is not None and zone in op.dem.tables:
        t = op.dem.tables[zone]
        ok = t.valid & (t.n > 0)
        ax.plot(t.theta_deg[ok], t.v_avg_mps[ok], "s--", color="tab:purple", ms=4, lw=1.2, label=f"{op.dem.label} (avg)")
        ax.fill_between(t.theta_deg[ok], t.v_min_mps[ok], t.v_max_mps[ok], color="tab:purple", alpha=0.08)
    draw_recorded_speeds(ax, op.recorded, zone)
    finish_speed_axes(ax, zone, f"{op.case.name}: {zone}")
    fig.tight_layout()
    return _png(fig)


# ------------------------------------------------------------------ tables
def _flatten(prefix: str, value, out: list) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    elif isinstance(value, (list, tuple)) and value and all(isinstance(v, dict) for v in value):
        for i, v in enumerate(value):
            _flatten(f"{prefix}[{i}]", v, out)
    elif value is not None:
        out.append((prefix, value if not isinstance(value, (list, tuple)) else ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value)))


def inputs_frame(op: OperatingPointComparison) -> pd.DataFrame:
    data = op.case.model_dump()
    rows: list = [("name", op.case.name)]
    if op.case.description:
        rows.append(("description", op.case.description))
    rows.append(("file", op.case.source or ""))
    for section in INPUT_SECTIONS:
        if data.get(section) is not None:
            _flatten(section, data[section], rows)
    for rec in op.recorded:
        rows.append((f"recording ({rec.zone})", f"{rec.label}: {rec.file}" + (" (raw tracks, binned)" if rec.binned_from_tracks else "")))
    rows.append(("Roberts variants", "; ".join(op.flows)))
    rows.append(("DEM", str(op.dem.directory) if op.dem is not None else "none"))
    return pd.DataFrame(rows, columns=["key", "value"])


def checks_frame(op: OperatingPointComparison) -> pd.DataFrame:
    rows = []
    for label, flow in op.flows.items():
        for c in flow.checks:
            rows.append({"variant": label, **c.as_dict()})
    return pd.DataFrame(rows, columns=["variant", "name", "value", "limit", "ok", "message"])


def _num(value, digits: int = 3) -> str:
    if value is None or isinstance(value, bool):
        return "–" if value is None else ("yes" if value else "no")
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if not math.isfinite(v):
            return "–"
        return f"{v:.{digits}g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}"
    return str(value)


def _cells(rows: list[dict], columns: list[tuple[str, str]]) -> dict:
    return {"head": [h for _, h in columns], "rows": [[_num(r.get(k)) for k, _ in columns] for r in rows]}


def _slug(i: int) -> str:
    return f"case{i}"


@dataclass
class Plot:
    file: str
    title: str
    png: bytes

    @property
    def data_uri(self) -> str:
        return "data:image/png;base64," + base64.b64encode(self.png).decode("ascii")


def _environment() -> jinja2.Environment:
    loader = jinja2.FileSystemLoader(str(resources.files("chutecli.templates")))
    env = jinja2.Environment(loader=loader, autoescape=True, undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True)
    env.filters["num"] = _num
    return env


def _safe_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "case"


def write_report(ops: list[OperatingPointComparison], out: Path, diagnosis: Optional[dict] = None) -> list[Path]:
    """Write report.html, the plots (PNG), the tables (CSV) and summary.json into ``out``.

    ``diagnosis`` is the section of :func:`chutecli.report.diagnosis.diagnosis_section`
    (``chute diagnose``), shown after the summary; its plots count with the others.
    """
    from chutecli import __version__

    out.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    sections, summary_cases, all_rows = [], [], []
    for op in ops:
        slug = _slug(op.index)
        plots = [Plot(f"{slug}_geometry.png", "Geometry and stream", plot_geometry(op))]
        for zone in _zones_to_plot(op):
            plots.append(Plot(f"{slug}_{zone}_velocity.png", f"Velocity through the {zone}", plot_zone(op, zone)))
        inputs = inputs_frame(op)
        checks = checks_frame(op)
        errors = op.comparison.table()
        bins = op.comparison.bins_frame()
        for p in plots:
            files.append(atomic_write(out / p.file, lambda path, b=p.png: path.write_bytes(b)))
        files.append(write_csv(out / f"{slug}_inputs.csv", inputs))
        files.append(write_csv(out / f"{slug}_checks.csv", checks))
        files.append(write_csv(out / f"{slug}_errors.csv", errors))
        files.append(write_csv(out / f"{slug}_bins.csv", bins))
        rows = op.comparison.rows
        all_rows.extend(rows)
        error_tables = []
        for zone in ("hood", "spoon", "trajectory"):
            for rec in [r for r in op.recorded if r.zone == zone]:
                zrows = [r for r in rows if r["zone"] == zone and r["recording"] == rec.label]
                if zrows:
                    cols = ERROR_COLUMNS["trajectory" if zone == "trajectory" else "velocity"]
                    error_tables.append({"zone": zone, "recording": rec.label, **_cells(zrows, cols)})
        sections.append({
            "slug": slug, "name": op.case.name, "description": op.case.description or "",
            "source": op.case.source or "", "inputs": inputs.to_dict("records"), "plots": plots,
            "errors": error_tables, "checks": checks.to_dict("records"), "notes": op.comparison.notes,
            "dem": op.dem.summary if op.dem is not None else None,
            "dem_dir": str(op.dem.directory) if op.dem is not None else "",
        })
        summary_cases.append({
            "index": op.index, "name": op.case.name, "source": op.case.source,
            "inputs": dict(zip(inputs.key, inputs.value)), "errors": rows, "bins": bins.to_dict("records"),
            "checks": checks.to_dict("records"), "notes": op.comparison.notes,
            "roberts": {label: flow.summary() for label, flow in op.flows.items()},
            "dem": {"directory": str(op.dem.directory), "summary": op.dem.summary} if op.dem is not None else None,
            "plots": [p.file for p in plots],
        })
    summary_cols = [("case", "case"), ("zone", "zone"), ("method", "method"), ("stream", "stream"), ("bins", "bins"),
                    ("rmse_mps", "RMSE [m/s]"), ("bias_mps", "bias [m/s]"), ("exit_error_pct", "exit error [%]"),
                    ("share_inside_min_max", "inside min–max"), ("z_rms", "RMS z"),
                    ("rmse_m", "RMSE [m]"), ("bias_m", "bias [m]")]
    # columns no row fills (the trajectory's metres when no case has an envelope) are left out of the HTML
    summary_cols = [(k, h) for k, h in summary_cols if k in ("case", "zone", "method") or any(r.get(k) not in (None, "") for r in all_rows)]
    summary_frame = pd.DataFrame(all_rows)
    files.append(write_csv(out / "comparison.csv", summary_frame))
    spread_note = (f"Standardised residual z = (model − v_avg) / (s / √n). s is the recording's v_std_mps where given; "
                   f"otherwise it is estimated from the range as s = (v_max − v_min) / {RANGE_TO_STD:g} "
                   "(a range-based estimate, not a measured standard deviation).")
    html = _environment().get_template(TEMPLATE).render(
        version=__version__, cases=sections, summary=_cells(all_rows, summary_cols), spread_note=spread_note,
        n_plots=sum(len(s["plots"]) for s in sections) + (len(diagnosis["plots"]) if diagnosis else 0),
        diagnosis=diagnosis,
    )
    files.append(write_json(out / "summary.json", {"cases": summary_cases, "comparison": all_rows,
                                                   "spread_note": spread_note}))
    files.append(atomic_write(out / "report.html", lambda p: p.write_text(html, encoding="utf-8")))
    return files
