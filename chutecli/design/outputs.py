"""What ``chute design`` writes: the designed case file (commented), the checks, the trade-off, plots.

The designed case is the brief's own text with its ``hood``, ``spoon`` and ``recordings``
sections replaced (recordings belong to the old geometry) and the measured entries
dropped; each designed value carries a comment saying which rule or choice set it.  It
is validated by the loader before it is written.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pandas as pd
import yaml

from chutecli import __version__
from chutecli.design.layout import nominal_point
from chutecli.design.search import DesignResult, Evaluation, dominated, where
from chutecli.errors import CaseError
from chutecli.io import atomic_write, write_csv, write_json, write_text
from chutecli.spec.files import read_text
from chutecli.spec.loader import case_from_mapping

_TOP_KEY = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*):")


def _drop_sections(text: str, names: set[str]) -> str:
    """The YAML text without the named top-level sections (a section runs to the next top-level key)."""
    out, skipping = [], False
    for line in text.splitlines():
        m = _TOP_KEY.match(line)
        if m:
            skipping = m.group(1) in names
        if not skipping:
            out.append(line)
    return "\n".join(out).rstrip() + "\n"


def _set_in_section(text: str, section: str, key: str, value: float, comment: str) -> str:
    """The YAML text with ``section.key`` (a block-style section's own line) set to ``value``."""
    out, inside = [], False
    for line in text.splitlines():
        m = _TOP_KEY.match(line)
        if m:
            inside = m.group(1) == section
        elif inside and re.match(rf"^  {key}:", line):
            line = f"  {key}: {_fmt(value)}    # {comment}"
        out.append(line)
    return "\n".join(out) + "\n"


def _put_in_section(text: str, section: str, key: str, value: float, comment: str) -> str:
    """As :func:`_set_in_section`, adding the key under the section's header when it is not there
    (and the section at the end when it is missing)."""
    lines = text.splitlines()
    header = next((i for i, line in enumerate(lines) if (m := _TOP_KEY.match(line)) and m.group(1) == section), None)
    if header is None:
        return text.rstrip("\n") + f"\n{section}:\n  {key}: {_fmt(value)}    # {comment}\n"
    end = next((i for i in range(header + 1, len(lines)) if _TOP_KEY.match(lines[i])), len(lines))
    if any(re.match(rf"^  {key}:", line) for line in lines[header + 1:end]):
        return _set_in_section(text, section, key, value, comment)
    if lines[header].rstrip().endswith("{}") or "{" in lines[header]:  # a flow-style section: not edited
        return text
    lines.insert(header + 1, f"  {key}: {_fmt(value)}    # {comment}")
    return "\n".join(lines) + "\n"


def design_point(result: DesignResult):
    """The operating point the designed file is written at: the envelope's top belt speed and feed rate."""
    return max(result.chosen.points, key=lambda p: (p.belt_speed_mps, p.feed_rate_tph))


def _drop_entries(text: str) -> str:
    return "\n".join(line for line in text.splitlines()
                     if not re.match(r"^\s+(hood_entry|spoon_entry):", line)) + "\n"


def _worst_text(e: Evaluation, rule: str, unit: str = "") -> str:
    w = e.worst().get(rule)
    if w is None:
        return "not read"
    r, p = w
    return f"worst {r.value:.3g}{unit} against {r.limit:.3g}{unit} {where(rule, p, r.note)}"


def _fmt(v: float) -> str:
    # the shortest text that reads back as the same float: the file is the design that was checked
    return repr(float(v))


def designed_case_text(result: DesignResult) -> str:
    """The designed case file: the brief's text, new hood and spoon with comments naming their rules."""
    brief = result.case
    d = brief.design
    e = result.chosen
    nominal = nominal_point(brief)
    text = read_text(brief.source) if brief.source and Path(brief.source).is_file() else ""
    text = _drop_entries(_drop_sections(text, {"hood", "spoon", "recordings"}))
    top = design_point(result)
    why = "the envelope's top point (chute design writes the case there)"
    text = _set_in_section(text, "feed_conveyor", "belt_speed_mps", top.belt_speed_mps, why)
    text = _set_in_section(text, "feed_conveyor", "feed_rate_tph", top.feed_rate_tph, why)
    text = _set_in_section(text, "receiving_conveyor", "belt_speed_mps", top.receiving_speed_mps,
                           "at the envelope's top point")
    mu = brief.chute_flow.equivalent_friction
    if mu is not None:  # the model the design was searched on (after --verify-dem's revision: DEM's fitted friction)
        text = _put_in_section(text, "chute_flow", "equivalent_friction", mu,
                               "the constant equivalent friction the design was searched on")
    feasible = "every rule kept at every operating point" if e.feasible else \
        "INFEASIBLE - best compromise; broken: " + "; ".join(e.shortfalls())
    points = ", ".join(p.label for p in e.points)
    head = (f"# Designed by chute design {__version__} from {brief.source}: {feasible}.\n"
            f"# Operating points: {points}; checks per point in checks.csv, the trade-off in pareto.csv.\n")
    blocks = []
    rules = d.rules
    if e.hood is not None:
        h, dh = e.hood, d.hood
        x = result.stage_x.get("hood", [math.nan] * 3)
        blocks.append(
            "hood:                               # designed (chute design; docs/design.md)\n"
            f"  centre_m: [{_fmt(h.centre_m[0])}, {_fmt(h.centre_m[1])}]   # the envelope's middle ({nominal.label}) meets "
            f"the hood {x[0]:.3f} s after discharge at {x[1]:.1f} deg (hood_impact_angle <= {rules.max_impact_angle_deg:g}: "
            f"{_worst_text(e, 'hood_impact_angle')})\n"
            f"  radius_m: {_fmt(h.radius_m)}                  # searched in [{dh.radius_min_m:g}, {dh.radius_max_m:g}]; "
            f"hood_contact (v^2 >= g R sin theta): {_worst_text(e, 'hood_contact')}\n"
            f"  theta_start_deg: {_fmt(h.theta_start_deg)}          # up to 10 deg above the envelope's highest impact, not behind a stream's entry; "
            f"clears_burden: {_worst_text(e, 'clears_burden', ' m')}\n"
            f"  theta_end_deg: {_fmt(h.theta_end_deg)}              # "
            + (f"searched with the spoon in [{dh.theta_end_deg:g}, {dh.theta_end_max_deg:g}] (design.hood.theta_end_*)"
               if dh.theta_end_max_deg is not None else "design.hood.theta_end_deg")
            + f"; surfaces_clear: {_worst_text(e, 'surfaces_clear', ' m')}\n"
            f"  width_m: {_fmt(h.width_m)}                    # design.hood.width_m; hood_thin_stream: "
            f"{_worst_text(e, 'hood_thin_stream')}\n"
            f"  liner: {h.liner}                   # design.hood.liner\n")
    s, ds = e.spoon, d.spoon
    x = result.stage_x.get("spoon", [math.nan] * 4)
    blocks.append(
        "spoon:                              # designed (chute design; docs/design.md)\n"
        f"  centre_m: [{_fmt(s.centre_m[0])}, {_fmt(s.centre_m[1])}]   # the envelope's middle meets the spoon "
        f"{x[0]:.3f} s after leaving the {'hood' if e.hood is not None else 'pulley'} at {x[1]:.1f} deg "
        f"(spoon_impact_angle <= {rules.max_impact_angle_deg:g}: {_worst_text(e, 'spoon_impact_angle')}; spoon_bounce: "
        f"{_worst_text(e, 'spoon_bounce')})\n"
        f"  radius_m: {_fmt(s.radius_m)}                  # searched in [{ds.radius_min_m:g}, {ds.radius_max_m:g}]\n"
        f"  theta_start_deg: {_fmt(s.theta_start_deg)}          # up to 10 deg before the envelope's lowest impact, not behind a stream's entry; "
        f"surfaces_clear: {_worst_text(e, 'surfaces_clear', ' m')}\n"
        f"  theta_end_deg: {_fmt(s.theta_end_deg)}            # exit_vs_belt_speed within +-{100 * rules.belt_speed_band:g} %: "
        f"{_worst_text(e, 'exit_vs_belt_speed')}; landing_angle: {_worst_text(e, 'landing_angle')}\n"
        f"  width_m: {_fmt(s.width_m)}                    # design.spoon.width_m; spoon_thin_stream: "
        f"{_worst_text(e, 'spoon_thin_stream')}\n"
        f"  liner: {s.liner}                   # design.spoon.liner\n"
        + (f"  exit_straight_m: {_fmt(s.exit_straight_m)}          # searched in [0, {ds.exit_straight_max_m:g}]\n"
           if s.exit_straight_m > 0 else "")
        + (f"  converging: {{from_theta_deg: {_fmt(s.converging.from_theta_deg)}, exit_width_m: "
           f"{_fmt(s.converging.exit_width_m)}}}   # design.spoon.converging_*: "
           f"{100 * ds.converging_from_share:g} % along the arc\n" if s.converging is not None else ""))
    return head + text + "".join(blocks)


def checks_table(result: DesignResult) -> pd.DataFrame:
    """Every rule at every operating point, for the design and (when the brief has them) the given surfaces."""
    rows = []
    for geometry, e in (("designed", result.chosen), ("given", result.given)):
        if e is None:
            continue
        for p, readings, why in zip(e.points, e.readings, e.failures):
            base = {"geometry": geometry, "belt_speed_mps": p.belt_speed_mps, "feed_rate_tph": p.feed_rate_tph,
                    "receiving_speed_mps": p.receiving_speed_mps}
            if why:
                rows.append({**base, "rule": "stream_path", "value": math.nan, "limit": math.nan, "margin": -1.0,
                             "ok": False, "note": why})
            for r in readings:
                rows.append({**base, "rule": r.rule, "value": r.value, "limit": r.limit, "margin": r.margin,
                             "ok": r.ok, "note": ""})
        for whole in e.geometry:
            rows.append({"geometry": geometry, "belt_speed_mps": math.nan, "feed_rate_tph": math.nan,
                         "receiving_speed_mps": math.nan, "rule": whole.rule, "value": whole.value,
                         "limit": whole.limit, "margin": whole.margin, "ok": whole.ok,
                         "note": "all operating points" + (f"; {whole.note}" if whole.note else "")})
    return pd.DataFrame(rows)


def side_by_side(result: DesignResult) -> pd.DataFrame:
    """Worst value of each rule over the envelope: designed against given."""
    rows = {}
    for geometry, e in (("designed", result.chosen), ("given", result.given)):
        if e is None:
            continue
        for rule, (r, p) in e.worst().items():
            rows.setdefault(rule, {"rule": rule, "limit": r.limit})
            rows[rule][f"{geometry}_worst"] = r.value
            rows[rule][f"{geometry}_ok"] = r.ok
            rows[rule][f"{geometry}_at"] = where(rule, p, r.note)
        if any(e.failures):
            rows.setdefault("stream_path", {"rule": "stream_path", "limit": math.nan})
            rows["stream_path"][f"{geometry}_ok"] = False
    return pd.DataFrame(list(rows.values()))


def pareto_table(result: DesignResult) -> pd.DataFrame:
    frame = pd.DataFrame([r.as_dict(result.case) for r in result.pareto])
    if len(frame):
        frame["dominated"] = dominated(result.pareto, result.case)
    return frame


def summary(result: DesignResult, seconds: float) -> dict:
    e = result.chosen
    return {
        "case": result.case.name, "feasible": e.feasible, "shortfalls": e.shortfalls(),
        "seconds": seconds, "evaluations": result.evaluations,
        "operating_points": [p.label for p in e.points],
        "hood": e.hood.model_dump() if e.hood is not None else None, "spoon": e.spoon.model_dump(),
        "worst": {k: {"value": r.value, "limit": r.limit, "margin": r.margin, "ok": r.ok, "at": p.label}
                  for k, (r, p) in e.worst().items()},
        "given_feasible": result.given.feasible if result.given is not None else None,
    }


def plot_design(result: DesignResult, path: Path) -> None:
    """The designed (and given) transfer with the stream of every operating point."""
    import matplotlib.pyplot as plt

    from chutecli.report.plots import _STYLE, draw_transfer

    panels = [("designed", result.chosen)] + ([("given", result.given)] if result.given is not None else [])
    fig, axes = plt.subplots(1, len(panels), figsize=(7 * len(panels), 6), squeeze=False)
    cmap = plt.get_cmap("viridis")
    for ax, (title, e) in zip(axes[0], panels):
        draw_transfer(ax, result.case.model_copy(update={"hood": e.hood, "spoon": e.spoon}))
        n = max(len(e.points) - 1, 1)
        for k, (p, f) in enumerate(zip(e.points, e.flows)):
            if f is None:
                continue
            colour = cmap(k / n)
            for part in (f.discharge, f.free_fall, f.landing):
                if part is not None:
                    ax.plot(part.x_m, part.z_m, color=colour, lw=1.2, label=p.label if part is f.discharge else None)
        box = result.case.design.space
        ax.add_patch(plt.Rectangle((box.x_min_m, box.z_min_m), box.x_max_m - box.x_min_m, box.z_max_m - box.z_min_m,
                                   fill=False, ls=":", color="0.5", label="design.space"))
        ok = "every rule kept" if e.feasible else f"{len(e.shortfalls())} rule(s) broken"
        ax.set_title(f"{title}: {ok}", fontsize=10)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x from pulley centre [m]")
        ax.set_ylabel("z from pulley centre [m]")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc="lower left")
    fig.suptitle(result.case.name)
    fig.tight_layout()
    fig.savefig(path, format="png", **_STYLE)
    plt.close(fig)


def plot_speeds(result: DesignResult, path: Path) -> None:
    """Stream speed along hood and spoon at every operating point of the design."""
    import matplotlib.pyplot as plt

    from chutecli.report.plots import _STYLE

    e = result.chosen
    zones = [z for z in ("hood", "spoon") if getattr(e, z) is not None]
    fig, axes = plt.subplots(1, len(zones), figsize=(6 * len(zones), 4.2), squeeze=False)
    cmap = plt.get_cmap("viridis")
    n = max(len(e.points) - 1, 1)
    for ax, zone in zip(axes[0], zones):
        for k, (p, f) in enumerate(zip(e.points, e.flows)):
            z = getattr(f, zone) if f is not None else None
            if z is not None:
                ax.plot(*z.curve(), color=cmap(k / n), label=p.label)
            if zone == "spoon" and f is not None:
                ax.axhline(p.receiving_speed_mps, color=cmap(k / n), ls=":", lw=0.8)
        if zone == "hood":
            ax.invert_xaxis()
        ax.set_xlabel("θ [deg] (flow direction to the right)")
        ax.set_ylabel("stream speed [m/s]")
        ax.set_title(f"{zone} (dotted: receiving belt speed)" if zone == "spoon" else zone)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, format="png", **_STYLE)
    plt.close(fig)


def write_design_outputs(result: DesignResult, out: Path, seconds: float) -> list[Path]:
    """designed.yaml (or compromise.yaml), checks.csv, side_by_side.csv, pareto.csv, summary.json, two plots."""
    out.mkdir(parents=True, exist_ok=True)
    text = designed_case_text(result)
    name = "designed.yaml" if result.chosen.feasible else "compromise.yaml"
    files = []
    try:  # the file must load as it is written (relative paths resolve beside it)
        case_from_mapping(yaml.safe_load(text), out / name)
        files.append(write_text(out / name, text))
    except CaseError as exc:
        if result.chosen.feasible:
            raise
        # a compromise may break what the loader asks (a spoon exit below the belt): not written as a case
        files.append(write_text(out / "compromise.txt", f"# not a valid case: {exc}\n" + text))
    files += [
        write_csv(out / "checks.csv", checks_table(result)),
        write_csv(out / "side_by_side.csv", side_by_side(result)),
        write_csv(out / "pareto.csv", pareto_table(result)),
        write_json(out / "summary.json", summary(result, seconds)),
        atomic_write(out / "design.png", lambda p: plot_design(result, p)),
        atomic_write(out / "speeds.png", lambda p: plot_speeds(result, p)),
    ]
    return files


__all__ = ["designed_case_text", "checks_table", "side_by_side", "pareto_table", "write_design_outputs"]
