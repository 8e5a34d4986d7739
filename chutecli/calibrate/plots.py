"""Plots of calibrations and sweeps (PNG, matplotlib's non-interactive backend)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

_STYLE = {"dpi": 130}


def plot_calibration(result, path: Path) -> None:
    """One panel per measured quantity: simulated against the parameter, the fit, the
    measurement with its uncertainty, the value it gives and the confirming run."""
    qs = result.quantities
    fig, axes = plt.subplots(1, len(qs), figsize=(4.6 * len(qs), 4.2), squeeze=False)
    for ax, q in zip(axes[0], qs):
        ax.plot(q.parameters, q.simulated, "o", color="tab:blue", label="bracketing runs")
        if q.fit is not None:
            lo, hi = q.fit.bracket
            pad = 0.1 * (hi - lo)
            grid = np.linspace(lo - pad, hi + pad, 100)
            ax.plot(grid, q.fit(grid), "-", color="tab:blue", lw=1, label=q.fit.kind)
        ax.axhspan(q.measured - q.uncertainty, q.measured + q.uncertainty, color="tab:orange", alpha=0.25)
        ax.axhline(q.measured, color="tab:orange", lw=1.5, label="measured ± uncertainty")
        if q.parameter is not None:
            ax.axvline(q.parameter, color="tab:green", ls="--", lw=1, label=f"this quantity: {q.parameter:.3f}")
        if result.confirm is not None:
            v = result.confirm.quantities.get(q.quantity)
            if v is not None and math.isfinite(v):
                ax.plot([result.overall], [v], "*", color="tab:red", ms=12, label=f"confirming run at {result.overall:g}")
        title = q.quantity
        if q.sensitivity is not None:
            title += f"\nd/dp = {q.sensitivity:.3g}" + ("" if q.determinable else " - cannot determine it")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(result.parameter)
        ax.set_ylabel(q.quantity)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    overall = "" if result.overall is None else f": {result.parameter} = {result.overall:g}"
    fig.suptitle(f"{result.case.name} - {result.test} calibration{overall}")
    fig.tight_layout()
    fig.savefig(path, format="png", **_STYLE)
    plt.close(fig)


def plot_sweep_output(table: pd.DataFrame, keys: list[str], output: str, path: Path, title: str) -> None:
    """One output of a sweep against the first varied key, one line per combination of the others."""
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    x_key = keys[0]
    others = keys[1:]
    ok = table[table["status"] == "ok"]
    # a list-valued key (a spoon's centre_m) groups as a tuple: pandas cannot hash lists
    ok = ok.assign(**{k: ok[k].map(lambda v: tuple(v) if isinstance(v, list) else v) for k in others})
    groups = ok.groupby(others, dropna=False) if others else [((), ok)]
    for label, group in groups:
        g = group.sort_values(x_key)
        if not isinstance(label, tuple):
            label = (label,)
        text = ", ".join(f"{k.split('.')[-1]} = {v:g}" if isinstance(v, (int, float)) else f"{k} = {v}"
                         for k, v in zip(others, label)) or output
        ax.plot(pd.to_numeric(g[x_key], errors="coerce"), g[output], "o-", label=text)
    ax.set_xlabel(x_key)
    ax.set_ylabel(output)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, format="png", **_STYLE)
    plt.close(fig)


def plot_sweep_profiles(profiles: pd.DataFrame, zone: str, path: Path, title: str, recordings=None) -> None:
    """Speed against θ in one zone for every run of a sweep (like the paper's Figure 12)."""
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    z = profiles[profiles["zone"] == zone]
    for run, g in z.groupby("run", sort=False):
        ax.plot(g["theta_deg"], g["v_mps"], "-", lw=1.3, label=str(run))
    if recordings is not None:
        for rec in recordings:
            if rec.zone == zone and hasattr(rec.data, "theta_deg"):
                ax.errorbar(rec.data.theta_deg, rec.data.v_avg_mps, fmt="ks", ms=4, label=rec.label or "recording")
    ax.set_xlabel("θ [deg]")
    ax.set_ylabel("speed [m/s]")
    if zone == "hood":
        ax.invert_xaxis()  # the hood flows towards decreasing θ
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, format="png", **_STYLE)
    plt.close(fig)
