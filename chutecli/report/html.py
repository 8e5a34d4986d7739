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


#: Colours of what is not a trajectory method, kept apart from the method families'.
ROBERTS_COLOUR = "k"
DEM_COLOUR = "tab:purple"
RECORDED_ENVELOPE_COLOUR = "0.45"


#: The discharge is drawn again, enlarged, when all of it fits in this share of the
#: drawing's width and height: a hood close to the pulley leaves the free flight a few
#: centimetres long.
INSET_WHEN_SHARE = 0.35


def _draw_stream(ax, op: OperatingPointComparison) -> None:
    """Transfer outline, method families, Roberts' free-flight paths, DEM and recorded envelopes."""
    from chutecli.report.plots import draw_method_families, draw_transfer

    case = op.case
    draw_transfer(ax, case)
    draw_method_families(ax, case, op.study.methods.values())
    if op.flows:
        f = op.default_flow
        for k, path in enumerate(p for p in (f.discharge, f.free_fall, f.landing) if p is not None):
            ax.plot(path.x_m, path.z_m, color=ROBERTS_COLOUR, lw=2, zorder=5,
                    label="Roberts: stream centroid in free fall" if k == 0 else None)
    if op.particles is not None:
        x, z, src = op.particles
        ax.scatter(x, z, s=2, color="tab:cyan", alpha=0.5, label=f"DEM particles ({src})", zorder=3)
    for rec in op.recorded:
        if isinstance(rec.data, Envelope):
            ax.fill_between(rec.data.x_m, rec.data.z_lower_m, rec.data.z_upper_m, color=RECORDED_ENVELOPE_COLOUR,
                            alpha=0.3, zorder=3, label=f"recorded envelope: {rec.label}")
    if op.dem is not None and op.dem.envelope is not None and op.dem.envelope.x_m.size:
        # drawn over the method families: the DEM stream is often short (a hood right after the pulley)
        e = op.dem.envelope
        ax.fill_between(e.x_m, e.z_lower_m, e.z_upper_m, color=DEM_COLOUR, alpha=0.35, lw=0, zorder=6)
        ax.plot(e.x_m, e.z_lower_m, color=DEM_COLOUR, lw=1.5, zorder=6, label="DEM stream envelope")
        ax.plot(e.x_m, e.z_upper_m, color=DEM_COLOUR, lw=1.5, zorder=6)


def _discharge_extent(op: OperatingPointComparison) -> Optional[tuple[float, float, float, float]]:
    """(x0, x1, z0, z1) of every method's free flight up to its first surface [m]."""
    from chutecli.report.plots import until_surface

    xs, zs = [], []
    for res in op.study.methods.values():
        for path in (res.paths.values() if res.applicable else ()):
            x, z = until_surface(op.case, *(np.asarray(a, dtype=float) for a in path))
            xs.append(x)
            zs.append(z)
    if not xs:
        return None
    x, z = np.concatenate(xs), np.concatenate(zs)
    return float(x.min()), float(x.max()), float(z.min()), float(z.max())


def plot_geometry(op: OperatingPointComparison) -> bytes:
    """The transfer with the stream: trajectory methods by family, Roberts' stream, DEM, envelopes;
    the discharge enlarged in an inset when it is short."""
    import matplotlib.pyplot as plt

    from chutecli.report.plots import finish_transfer_axes

    case = op.case
    fig, ax = plt.subplots(figsize=(8, 6.2))
    _draw_stream(ax, op)
    finish_transfer_axes(fig, ax, case, "free flight up to the first surface")
    extent = _discharge_extent(op)
    (x_lo, x_hi), (z_lo, z_hi) = ax.get_xlim(), ax.get_ylim()
    if (extent is not None and extent[1] - extent[0] < INSET_WHEN_SHARE * (x_hi - x_lo)
            and extent[3] - extent[2] < INSET_WHEN_SHARE * (z_hi - z_lo)):
        x0, x1, z0, z1 = extent
        pad = 0.15 * max(x1 - x0, z1 - z0, 0.02)
        inset = ax.inset_axes([0.58, 0.58, 0.4, 0.4])
        _draw_stream(inset, op)  # no legend: the main drawing has it
        inset.set_xlim(x0 - pad, x1 + pad)
        inset.set_ylim(z0 - pad, z1 + pad)
        inset.set_aspect("equal", adjustable="box")
        inset.tick_params(labelsize=7)
        inset.text(0.02, 0.97, "discharge, enlarged", transform=inset.transAxes, fontsize=8, va="top")
        inset.grid(True, lw=0.3)
        ax.indicate_inset_zoom(inset, edgecolor="0.4")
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

    fig, ax = plt.subplots(figsize=(7.2, 4.3))
    roberts_colours = ["tab:blue", "tab:green", "tab:red", "tab:olive", "tab:cyan"]
    for i, (label, flow) in enumerate(op.flows.items()):
        z = next((z for z in flow.zones if z.zone == zone), None)
        if z is not None:
            ax.plot(*z.curve(), color=roberts_colours[i % len(roberts_colours)], lw=2, label=label)
    if op.dem is not None and zone in op.dem.tables:
        t = op.dem.tables[zone]
        ok = t.valid & (t.n > 0)
        ax.plot(t.theta_deg[ok], t.v_avg_mps[ok], "s--", color=DEM_COLOUR, ms=4, lw=1.2, label=f"{op.dem.label} (avg)")
        ax.fill_between(t.theta_deg[ok], t.v_min_mps[ok], t.v_max_mps[ok], color=DEM_COLOUR, alpha=0.1,
                        label=f"{op.dem.label} (min–max)")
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
    """A number to ``digits`` significant figures ('–' for none or not finite)."""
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


def _fixed(form: str):
    def show(value) -> str:
        if value is None or isinstance(value, str):
            return value or "–"
        v = float(value)
        return form.format(v) if math.isfinite(v) else "–"
    return show


def _share(value) -> str:
    if value is None:
        return "–"
    v = float(value)
    return f"{100 * v:.0f} %" if math.isfinite(v) else "–"


#: How each quantity of the tables is shown: rounded to what it can mean.  Speeds to the
#: centimetre per second (rig readings are good to ~0.05 m/s), percentages to a tenth,
#: positions to the millimetre, standardised residuals to a tenth, shares to a percent.
CELL_FORMATS = {
    "bins": _fixed("{:.0f}"),
    "rmse_mps": _fixed("{:.2f}"), "bias_mps": _fixed("{:+.2f}"),
    "exit_theta_deg": _fixed("{:.0f}"), "exit_recorded_mps": _fixed("{:.2f}"), "exit_model_mps": _fixed("{:.2f}"),
    "exit_error_pct": _fixed("{:+.1f}"),
    "share_inside_min_max": _share, "share_abs_z_below_2": _share,
    "z_rms": _fixed("{:.1f}"), "z_max_abs": _fixed("{:.1f}"),
    "rmse_m": _fixed("{:.3f}"), "bias_m": _fixed("{:+.3f}"), "last_x_m": _fixed("{:.2f}"), "last_error_m": _fixed("{:+.3f}"),
}


def _cell(key: str, value) -> str:
    return CELL_FORMATS.get(key, _num)(value)


def _cells(rows: list[dict], columns: list[tuple[str, str]]) -> dict:
    return {"head": [h for _, h in columns], "rows": [[_cell(k, r.get(k)) for k, _ in columns] for r in rows]}


def _slug(i: int) -> str:
    return f"case{i}"


# ------------------------------------------------------------------ the answer
def exit_answer(op: OperatingPointComparison) -> list[dict]:
    """Per zone with a recorded speed table: the recorded exit and each method's, with its error.

    Without recordings, the exit speed each Roberts variant predicts, so the answer is never empty
    for a case with a hood or a spoon.
    """
    groups: list[dict] = []
    for row in op.comparison.rows:
        if row.get("zone") not in ("hood", "spoon"):
            continue
        key = (row["zone"], row["recording"])
        group = next((g for g in groups if g["key"] == key), None)
        if group is None:
            group = {"key": key, "case": op.case.name, "zone": row["zone"], "recording": row["recording"],
                     "recorded": _fixed("{:.2f} m/s")(row.get("exit_recorded_mps")),
                     "at": _fixed("{:.0f}°")(row.get("exit_theta_deg")), "methods": []}
            groups.append(group)
        group["methods"].append({"method": row["method"], "exit": _cell("exit_model_mps", row.get("exit_model_mps")),
                                 "error": _cell("exit_error_pct", row.get("exit_error_pct")),
                                 "rmse": _cell("rmse_mps", row.get("rmse_mps"))})
    if groups or not op.flows:
        return groups
    for zone in ("hood", "spoon"):
        methods = [{"method": label, "exit": _cell("exit_model_mps", z.exit_speed_mps), "error": "–", "rmse": "–"}
                   for label, flow in op.flows.items() for z in flow.zones if z.zone == zone]
        if methods:
            groups.append({"key": (zone, ""), "case": op.case.name, "zone": zone, "recording": "no recording",
                           "recorded": "–", "at": "", "methods": methods})
    return groups


def trajectory_answer(op: OperatingPointComparison) -> list[dict]:
    """Per method against a recorded envelope: RMSE of the lower and the upper stream."""
    out: dict[str, dict] = {}
    for row in op.comparison.rows:
        if row.get("zone") == "trajectory" and row.get("stream") in ("lower", "upper"):
            entry = out.setdefault(row["method"], {"case": op.case.name, "method": row["method"], "lower": "–", "upper": "–"})
            entry[row["stream"]] = _fixed("{:.0f}")(1000 * row["rmse_m"] if row.get("rmse_m") is not None else None)
    return list(out.values())


def failing_checks(op: OperatingPointComparison) -> list[dict]:
    """Each design check that fails in any Roberts variant, once: the message of the first variant
    that fails it, and the variants it fails in when that is not all of them."""
    by_name: dict[str, list[tuple[str, object]]] = {}
    for label, flow in op.flows.items():
        for c in flow.checks:
            by_name.setdefault(c.name, []).append((label, c))
    out = []
    for name, entries in by_name.items():
        failing = [(label, c) for label, c in entries if not c.ok]
        if not failing:
            continue
        only = "" if len(failing) == len(op.flows) else "only with " + ", ".join(label for label, _ in failing)
        out.append({"case": op.case.name, "name": name, "message": failing[0][1].message, "limit": failing[0][1].limit,
                    "only": only})
    return out


def checks_table(op: OperatingPointComparison) -> dict:
    """One row per design check: the guideline, the finding of the case as written (the first
    variant that has the check) and each Roberts variant's status (None where it has no such check)."""
    variants = list(op.flows)
    rows: dict[str, dict] = {}
    for k, flow in enumerate(op.flows.values()):
        for c in flow.checks:
            row = rows.setdefault(c.name, {"name": c.name, "limit": c.limit, "finding": c.message,
                                           "status": [None] * len(variants)})
            row["status"][k] = c.ok
    return {"variants": variants, "rows": list(rows.values())}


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


SPREAD_NOTE = ("Standardised residual z = (model − v_avg) / (s / √n). s is the recording's v_std_mps where given; "
               f"otherwise it is estimated from the range as s = (v_max − v_min) / {RANGE_TO_STD:g} "
               "(a range-based estimate, not a measured standard deviation).")
SUMMARY_COLUMNS = [("case", "case"), ("zone", "zone"), ("method", "method"), ("stream", "stream"), ("bins", "bins"),
                   ("rmse_mps", "RMSE [m/s]"), ("bias_mps", "bias [m/s]"), ("exit_error_pct", "exit error [%]"),
                   ("share_inside_min_max", "inside min–max"), ("z_rms", "RMS z"),
                   ("rmse_m", "RMSE [m]"), ("bias_m", "bias [m]")]


@dataclass
class View3D(Plot):
    caption: str = ""


def _views_3d(op: OperatingPointComparison, slug: str) -> list[View3D]:
    from chutecli.report.views import comparison_views

    return [View3D(f"{slug}_{v.stem}.png", v.title, v.png, v.caption) for v in comparison_views(op)]


def _liner_section(op: OperatingPointComparison, slug: str, wear) -> Optional[dict]:
    """The liner and belt section of one operating point (:mod:`chutecli.report.liner_report`), its
    DEM liner plot as a :class:`Plot`."""
    from chutecli.report.liner_report import liner_section

    flow_loads = op.default_flow.liner_loads() if op.flows else {}
    section = liner_section(op.dem.summary if op.dem is not None else None,
                            op.dem.directory if op.dem is not None else None, flow_loads, wear)
    if section is not None:
        section["plot"] = (Plot(f"{slug}_liners.png", f"Liner loads along θ (DEM): {op.case.name}", section["png"])
                           if section["png"] is not None else None)
    return section


def _case_section(op: OperatingPointComparison, out: Path, files: list[Path], views: bool = True,
                  wear=None) -> tuple[dict, dict]:
    """One operating point: its plots and tables written beside the report; the template's and
    summary.json's views of it.  ``views``: the off-screen 3-D pictures too (a few seconds each)."""
    slug = _slug(op.index)
    views_3d = _views_3d(op, slug) if views else []
    geometry = Plot(f"{slug}_geometry.png", f"Geometry and stream: {op.case.name}", plot_geometry(op))
    velocity = [Plot(f"{slug}_{zone}_velocity.png", f"Velocity through the {zone}: {op.case.name}", plot_zone(op, zone))
                for zone in _zones_to_plot(op)]
    inputs = inputs_frame(op)
    checks = checks_frame(op)
    bins = op.comparison.bins_frame()
    liners = _liner_section(op, slug, wear)
    liner_plots = [liners["plot"]] if liners is not None and liners["plot"] is not None else []
    for p in [*views_3d, geometry, *velocity, *liner_plots]:
        files.append(atomic_write(out / p.file, lambda path, b=p.png: path.write_bytes(b)))
    files.append(write_csv(out / f"{slug}_inputs.csv", inputs))
    files.append(write_csv(out / f"{slug}_checks.csv", checks))
    files.append(write_csv(out / f"{slug}_errors.csv", op.comparison.table()))
    files.append(write_csv(out / f"{slug}_bins.csv", bins))
    rows = op.comparison.rows
    error_tables = []
    for zone in ("hood", "spoon", "trajectory"):
        for rec in [r for r in op.recorded if r.zone == zone]:
            zrows = [r for r in rows if r["zone"] == zone and r["recording"] == rec.label]
            if zrows:
                cols = ERROR_COLUMNS["trajectory" if zone == "trajectory" else "velocity"]
                error_tables.append({"zone": zone, "recording": rec.label, **_cells(zrows, cols)})
    section = {
        "slug": slug, "name": op.case.name, "description": op.case.description or "",
        "source": op.case.source or "", "inputs": inputs.to_dict("records"),
        "geometry": geometry, "velocity": velocity, "views_3d": views_3d,
        "exit": exit_answer(op), "trajectory": trajectory_answer(op), "failing": failing_checks(op),
        "errors": error_tables, "checks": checks_table(op), "notes": op.comparison.notes,
        "dem": op.dem.summary if op.dem is not None else None,
        "dem_dir": str(op.dem.directory) if op.dem is not None else "",
        "liners": liners,
    }
    summary = {
        "index": op.index, "name": op.case.name, "source": op.case.source,
        "inputs": dict(zip(inputs.key, inputs.value)), "errors": rows, "bins": bins.to_dict("records"),
        "checks": checks.to_dict("records"), "notes": op.comparison.notes,
        "roberts": {label: flow.summary() for label, flow in op.flows.items()},
        "dem": {"directory": str(op.dem.directory), "summary": op.dem.summary} if op.dem is not None else None,
        "plots": [p.file for p in (*views_3d, geometry, *velocity, *liner_plots)],
        "liners": {k: v for k, v in liners.items() if k not in ("png", "plot")} if liners is not None else None,
    }
    return section, summary


def write_report(ops: list[OperatingPointComparison], out: Path, diagnosis: Optional[dict] = None,
                 views: bool = True, wear=None) -> list[Path]:
    """Write report.html, the plots (PNG), the tables (CSV) and summary.json into ``out``.

    The page leads with the answer (exit velocity and its error per method, the design checks
    that fail, the diagnosis verdict), then the velocity plots, the geometry, the diagnosis
    (``chute diagnose``: the section of :func:`chutecli.report.diagnosis.diagnosis_section`),
    the tables, and the inputs folded away.  ``views``: the geometry section opens with the
    off-screen 3-D views (:mod:`chutecli.report.views`) of every operating point.  ``wear``: a
    :class:`chutecli.report.liner_report.WearBasis` for the liner section's wear lives (none without).
    """
    from chutecli import __version__

    out.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    sections, summary_cases = [], []
    for op in ops:
        section, summary = _case_section(op, out, files, views, wear)
        sections.append(section)
        summary_cases.append(summary)
    all_rows = [row for op in ops for row in op.comparison.rows]
    # columns no row fills (the trajectory's metres when no case has an envelope) are left out of the HTML
    summary_cols = [(k, h) for k, h in SUMMARY_COLUMNS
                    if k in ("case", "zone", "method") or any(r.get(k) not in (None, "") for r in all_rows)]
    files.append(write_csv(out / "comparison.csv", pd.DataFrame(all_rows)))
    velocity = [p for s in sections for p in s["velocity"]]
    html = _environment().get_template(TEMPLATE).render(
        version=__version__, cases=sections, summary=_cells(all_rows, summary_cols), spread_note=SPREAD_NOTE,
        lead=velocity[0] if velocity else None, more_velocity=velocity[1:],
        n_plots=sum(1 + len(s["velocity"]) + len(s["views_3d"]) + int(bool(s["liners"] and s["liners"]["plot"]))
                    for s in sections) + (len(diagnosis["plots"]) if diagnosis else 0),
        diagnosis=diagnosis,
    )
    files.append(write_json(out / "summary.json", {"cases": summary_cases, "comparison": all_rows,
                                                   "spread_note": SPREAD_NOTE}))
    files.append(atomic_write(out / "report.html", lambda p: p.write_text(html, encoding="utf-8")))
    return files
