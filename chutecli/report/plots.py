"""Plots of the analytic models (PNG, matplotlib's non-interactive backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from chutecli.geometry.arcs import arc_point, first_impact  # noqa: E402
from chutecli.tables import VelocityTable  # noqa: E402

_STYLE = {"dpi": 130}


#: Colours of the transfer's parts; hood and spoon differ so a reader tells them apart at a glance.
SURFACE_COLOURS = {"hood": "#8c564b", "spoon": "#2a9d8f"}
#: Trajectory methods are drawn by family (one colour and one legend entry each), since most
#: of their curves lie within millimetres of each other; the family is whether air drag acts.
METHOD_FAMILIES = {False: ("classic methods, vacuum", "tab:blue"), True: ("with air drag (Korzen)", "tab:orange")}


def draw_transfer(ax, case, *, belt_length_m: float = 0.5) -> None:
    """Pulley, feed belt, hood, spoon and receiving belt outlines in the pulley frame."""
    fc = case.feed_conveyor
    t = np.linspace(0, 2 * np.pi, 361)
    rp, rb = fc.pulley_diameter_m / 2, fc.belt_radius_m
    ax.fill(rp * np.cos(t), rp * np.sin(t), color="0.85", zorder=1)
    ax.plot(rb * np.cos(t), rb * np.sin(t), color="0.4", lw=0.8, zorder=1)
    beta = np.radians(fc.inclination_deg)
    # Belt tangent point at θ = −β from top dead centre; the belt runs back down the incline.
    xt, zt = -rb * np.sin(beta), rb * np.cos(beta)
    ax.plot([xt - belt_length_m * np.cos(beta), xt], [zt - belt_length_m * np.sin(beta), zt], color="0.2", lw=2)
    for kind in ("hood", "spoon"):
        arc = getattr(case, kind)
        if arc is None:
            continue
        th = np.linspace(arc.theta_start_deg, arc.theta_end_deg, 200)
        x, z = arc_point(kind, arc.centre_m, arc.radius_m, th).T
        ax.plot(x, z, color=SURFACE_COLOURS[kind], lw=3.5, solid_capstyle="butt", label=kind, zorder=4)
    rc = case.receiving_conveyor
    if rc is not None:
        ax.axhline(rc.surface_z_m, color="0.2", lw=2, zorder=1)


def until_surface(case, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A free-flight path up to where it first meets the hood or the spoon (the whole path if neither).

    A free flight stops at the first surface: drawn on, it would pass through the hood.
    """
    cut = (x.size, 0.0)
    for kind in ("hood", "spoon"):
        arc = getattr(case, kind)
        if arc is None:
            continue
        hit = first_impact(kind, arc.centre_m, arc.radius_m, (arc.theta_start_deg, arc.theta_end_deg), x, z)
        if hit.index >= 0 and (hit.index, hit.fraction) < cut:
            cut = (hit.index, hit.fraction)
    i, f = cut
    if i >= x.size - 1:
        return x, z
    xe, ze = x[i] + f * (x[i + 1] - x[i]), z[i] + f * (z[i + 1] - z[i])
    return np.r_[x[: i + 1], xe], np.r_[z[: i + 1], ze]


def draw_method_families(ax, case, methods) -> None:
    """Every applicable method's lower (solid) and upper (dashed) stream, one colour per family,
    each path ending where it meets a surface; one legend entry per family and stream."""
    members: dict[bool, list[str]] = {}
    for res in methods:
        if not res.applicable:
            continue
        label, colour = METHOD_FAMILIES[bool(res.drag)]
        first = bool(res.drag) not in members
        members.setdefault(bool(res.drag), []).append(res.label)
        for stream, style in (("lower", "-"), ("upper", "--")):
            if stream in res.paths:
                x, z = until_surface(case, *(np.asarray(a, dtype=float) for a in res.paths[stream]))
                ax.plot(x, z, style, color=colour, lw=1.0, alpha=0.8, zorder=2,
                        label=f"{label}: {stream} streams" if first else None)


def finish_transfer_axes(fig, ax, case, note: str) -> None:
    """Title, labels, equal aspect and legend of a drawing in the pulley frame."""
    fc = case.feed_conveyor
    ax.set_title(f"{case.name}\nbelt {fc.belt_speed_mps:g} m/s, {fc.feed_rate_tph:g} t/h; {note}", fontsize=10)
    ax.set_xlabel("x from pulley centre [m]")
    ax.set_ylabel("z from pulley centre [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.3)
    entries = len(ax.get_legend_handles_labels()[1])
    ax.legend(fontsize=8, loc="lower left", framealpha=0.9, ncol=2 if entries > 8 else 1)
    fig.tight_layout()


def plot_trajectories(study, path: Path) -> None:
    """Every method's lower and upper stream, each in its own colour, like the paper's Figure 8
    (the report groups them by family instead; here telling the methods apart is the point)."""
    fig, ax = plt.subplots(figsize=(9, 7))
    draw_transfer(ax, study.case)
    cmap = plt.get_cmap("tab10")
    for i, res in enumerate(r for r in study.methods.values() if r.applicable):
        for stream, style in (("lower", "-"), ("upper", "--")):
            if stream in res.paths:
                x, z = until_surface(study.case, *(np.asarray(a, dtype=float) for a in res.paths[stream]))
                ax.plot(x, z, style, color=cmap(i % 10), lw=1.3, label=res.label if stream == "lower" else None)
    for env in study.envelopes:
        ax.fill_between(env.x_m, env.z_lower_m, env.z_upper_m, color="k", alpha=0.15, label=f"recorded: {Path(env.source).name}")
    finish_transfer_axes(fig, ax, study.case, "solid: lower streams, dashed: upper streams")
    fig.savefig(path, format="png", **_STYLE)
    plt.close(fig)


def draw_recorded_speeds(ax, recordings, zone: str) -> None:
    """Each recorded table of the zone: average with min–max bars (offset so they don't hide each other)."""
    cmap = plt.get_cmap("tab10")
    for k, rec in enumerate(r for r in recordings if r.zone == zone and isinstance(r.data, VelocityTable)):
        t = rec.data
        ok = t.valid
        yerr = np.vstack([t.v_avg_mps[ok] - t.v_min_mps[ok], t.v_max_mps[ok] - t.v_avg_mps[ok]])
        ax.errorbar(t.theta_deg[ok] + 0.4 * k, t.v_avg_mps[ok], yerr=np.where(np.isfinite(yerr), yerr, 0), fmt="o",
                    color="k" if k == 0 else cmap((k + 5) % 10), ms=5, capsize=3, label=f"{rec.label} (avg, min–max)")


def finish_speed_axes(ax, zone: str, title: str) -> None:
    """Labels of a speed-against-θ plot, the axis running in the flow's direction."""
    if zone == "hood":
        ax.invert_xaxis()  # the hood flows towards decreasing θ
    ax.set_xlabel("θ [deg] (flow direction to the right)")
    ax.set_ylabel("stream speed [m/s]")
    ax.set_title(title)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)


def plot_flow(result, recordings, path: Path) -> None:
    """Speed against θ per zone, with each recording's average and min–max band."""
    zones = result.zones
    fig, axes = plt.subplots(1, len(zones), figsize=(6 * len(zones), 4.5), squeeze=False)
    for ax, zone in zip(axes[0], zones):
        ax.plot(*zone.curve(), color="tab:blue", lw=2, label="Roberts")
        draw_recorded_speeds(ax, recordings, zone.zone)
        finish_speed_axes(ax, zone.zone, f"{zone.zone}: {zone.entry_speed_mps:.2f} → {zone.exit_speed_mps:.2f} m/s")
    fig.suptitle(result.case.name)
    fig.tight_layout()
    fig.savefig(path, format="png", **_STYLE)
    plt.close(fig)


#: What :func:`plot_liner_maps` draws along θ, one panel each: column, axis label, scale to the unit shown.
LINER_PANELS = (
    ("normal_pressure_pa", "normal pressure [kPa]", 1e-3),
    ("shear_stress_pa", "shear stress [kPa]", 1e-3),
    ("wear_power_wm2", "Finnie wear power per unit k [W/m²]", 1.0),
)
#: Drawn too where the run has a contact dump (chutecli.analysis.liner_contacts).
CONTACT_PANELS = (
    ("impact_rate_hz_m2", "impacts [1/(m² s)]", 1.0),
    ("residence_s", "residence [s] (Little's law)", 1.0),
)


def plot_liner_maps(facets, path: Path, *, analytic=None) -> None:
    """Liner loads along θ on each arc's strip, per degree: the most loaded lane across the width
    (solid) and the width average (dotted), with the peak marked.

    ``analytic`` maps a panel's column to ``{mesh: (theta_deg, values)}`` curves drawn
    dashed beside the DEM (the analytic counterparts of :mod:`chutecli.physics.liner_loads`).
    """
    strips = [m for m in ("hood", "spoon") if (facets["mesh"] == m).any()]
    panels = [p for p in (*LINER_PANELS, *CONTACT_PANELS) if p[0] in facets]
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 2.7 * len(panels)), sharex=True)
    for ax, (column, label, scale) in zip(np.atleast_1d(axes), panels):
        for mesh in strips:
            rows = facets[facets["mesh"] == mesh]
            theta, lane = rows["theta_deg"].round(0), rows["y_m"].round(3)
            area = rows["area_m2"]
            # a residence with no arrival in the window is infinite: not drawn
            load = rows[column].replace([np.inf, -np.inf], np.nan) * area
            per_lane = load.groupby([theta, lane]).sum() / area.groupby([theta, lane]).sum()
            top = per_lane.groupby(level=0).max()
            mean = load.groupby(theta).sum() / area.groupby(theta).sum()
            colour = SURFACE_COLOURS[mesh]
            ax.plot(top.index, top.to_numpy() * scale, "-", color=colour, label=f"{mesh} (DEM, most loaded lane)")
            ax.plot(mean.index, mean.to_numpy() * scale, ":", color=colour, label=f"{mesh} (DEM, width average)")
            if len(top) and np.isfinite(top.to_numpy()).any():
                i = int(np.nanargmax(top.to_numpy()))
                ax.annotate(f"peak {top.iloc[i] * scale:.3g} at θ = {top.index[i]:.0f}°",
                            (top.index[i], top.iloc[i] * scale), textcoords="offset points", xytext=(5, 5),
                            fontsize=7, color=colour)
            curve = (analytic or {}).get(column, {}).get(mesh)
            if curve is not None:
                ax.plot(curve[0], np.asarray(curve[1]) * scale, "--", color=colour, label=f"{mesh} (Roberts, along the arc)")
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
        if strips:
            ax.legend(fontsize=7)
    np.atleast_1d(axes)[-1].set_xlabel("θ [deg] (Roberts' angle from each arc's centre)")
    fig.suptitle("Liner loads over the steady window (DEM)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, format="png", **_STYLE)
    plt.close(fig)
