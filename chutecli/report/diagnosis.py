"""The diagnosis in pictures and tables: residuals before and after, fit profiles.

:func:`diagnosis_section` gives the section of the comparison report that
``chute diagnose`` writes; :func:`write_diagnosis` writes ``diagnosis.json`` and the
CSV tables beside it.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from chutecli.analysis.diagnosis import Diagnosis, standardised  # noqa: E402
from chutecli.report.html import Plot, _png  # noqa: E402
from chutecli.report.outputs import write_csv, write_json  # noqa: E402

_LABEL = {"speed": "speed [m/s]", "z_lower": "lower limit z [m]", "z_upper": "upper limit z [m]",
          "z_centre": "centre line z [m]", "z_width": "width [m]"}


def _fitted(d: Diagnosis):
    """The fit drawn as 'after': the verdict's, else the best-fitting candidate's."""
    chosen = d.chosen()
    if chosen is not None:
        return chosen
    ranked = sorted((f for f in d.fits.values() if f.applicable and f.prediction is not None), key=lambda f: f.chi2)
    return ranked[0] if ranked else None


def residual_plot(d: Diagnosis, op: int, zone: str) -> bytes:
    obs = d.obs
    fit = _fitted(d)
    sel = (obs.op == op) & (obs.zone == zone)
    quantities = list(pd.unique(obs[sel].quantity))
    fig, axes = plt.subplots(2, len(quantities), figsize=(6.2 * len(quantities), 6.0), squeeze=False,
                             gridspec_kw={"height_ratios": [2, 1]}, sharex="col")
    z0 = standardised(obs, d.base_prediction)
    z1 = standardised(obs, fit.prediction) if fit is not None else None
    for k, q in enumerate(quantities):
        idx = np.flatnonzero((sel & (obs.quantity == q)).to_numpy())
        g = obs.iloc[idx]
        x = g.position.to_numpy()
        top, bottom = axes[0][k], axes[1][k]
        top.errorbar(x, g.observed, yerr=1.96 * g.sigma, fmt="ko", ms=4, capsize=2, label="recorded (95 % of the error model)")
        top.plot(x, d.base_prediction[idx], "b-s", ms=3, label=f"{d.baseline} baseline")
        bottom.plot(x, z0[idx], "b-s", ms=3, label="baseline")
        if fit is not None:
            top.plot(x, fit.prediction[idx], "r-^", ms=3, label=f"with {fit.effect} ({fit.meaning})")
            bottom.plot(x, z1[idx], "r-^", ms=3, label=f"with {fit.effect}")
        for m in d.mismatch:
            if m.op == op and m.zone == zone and m.quantity == q:
                for ax in (top, bottom):
                    ax.axvspan(min(m.start, m.end), max(m.start, m.end), color="orange", alpha=0.15)
        bottom.axhline(0, color="0.5", lw=0.8)
        for s in (-2, 2):
            bottom.axhline(s, color="0.7", lw=0.6, ls="--")
        top.set_ylabel(_LABEL[q])
        bottom.set_ylabel("(recorded − model) / σ")
        bottom.set_xlabel("θ [deg]" if zone in ("hood", "spoon") else "x [m]")
        if zone == "hood":
            top.invert_xaxis()
        top.legend(fontsize=7)
        top.grid(alpha=0.3)
        bottom.grid(alpha=0.3)
    fig.suptitle(f"{d.ops[op].label}: {zone} (shaded: located mismatch)", fontsize=10)
    fig.tight_layout()
    return _png(fig)


def profile_plot(d: Diagnosis) -> bytes:
    fits = [f for f in d.fits.values() if f.applicable and f.profile]
    n = max(len(fits), 1)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    for ax in axes.ravel()[len(fits):]:
        ax.axis("off")
    for ax, f in zip(axes.ravel(), fits):
        x, c = np.array(f.profile).T
        ax.plot(x, c - d.chi2_base, "k.-", ms=3)
        ax.axvspan(*f.physical_range, color="green", alpha=0.12, label="physical range")
        ax.axvline(f.null_value, color="b", lw=0.8, label="baseline")
        ax.axvline(f.value, color="r", lw=0.8, label="fit")
        ax.set_title(f"{f.effect}{' (accepted)' if f.accepted else ''}", fontsize=9)
        ax.set_xlabel(f"{f.parameter} [{f.unit}]", fontsize=8)
        ax.set_ylabel("χ² − χ²(baseline)", fontsize=8)
        ax.grid(alpha=0.3)
    axes.ravel()[0].legend(fontsize=7)
    fig.tight_layout()
    return _png(fig)


def diagnosis_plots(d: Diagnosis) -> list[Plot]:
    plots = []
    for (op, zone), _ in d.obs.groupby(["op", "zone"], sort=True):
        plots.append(Plot(f"diagnosis_op{op}_{zone}.png", f"Residuals before and after: {d.ops[op].label}, {zone}",
                          residual_plot(d, int(op), str(zone))))
    plots.append(Plot("diagnosis_profiles.png", "Fit profile of every candidate (χ² against its parameter)", profile_plot(d)))
    return plots


CANDIDATE_COLUMNS = [
    ("effect", "effect"), ("parameter", "parameter"), ("value", "value"), ("interval", "95 % interval"),
    ("range", "plausible range (prior 95 %)"), ("delta_bic", "ΔBIC"), ("p_value", "LRT p"), ("probability", "posterior"),
    ("heldout_rmse_before", "held-out RMSE before [σ]"), ("heldout_rmse_after", "after [σ]"),
    ("accepted", "accepted"), ("meaning", "meaning"), ("why", "rejected because"),
]


def candidate_rows(d: Diagnosis) -> list[dict]:
    rows = []
    for f in d.fits.values():
        rows.append({
            "effect": f.effect, "parameter": f.parameter,
            "value": f.value, "interval": f"{f.interval[0]:.4g} – {f.interval[1]:.4g}" if f.applicable else "",
            "range": f"{f.physical_range[0]:.4g} – {f.physical_range[1]:.4g}" if f.applicable else "",
            "delta_bic": f.delta_bic, "p_value": f.p_value, "probability": f.probability,
            "heldout_rmse_before": f.heldout_rmse_before, "heldout_rmse_after": f.heldout_rmse_after,
            "accepted": "yes" if f.accepted else "no", "meaning": f.meaning if f.applicable else (f.reason or ""),
            "why": "; ".join(f.rejected_because),
        })
    return rows


RESOLVE_COLUMNS = [
    ("effect", "effect"), ("runs", "DEM values run"), ("emulator", "emulator"), ("screening_value", "screening value"),
    ("value", "DEM value"), ("interval", "95 % interval"), ("chi2_baseline", "χ² baseline run"), ("chi2", "χ² fitted"),
    ("p_value", "LRT p"), ("delta_bic", "ΔBIC"), ("heldout_rmse_before", "held-out RMSE before [σ]"),
    ("heldout_rmse_after", "after [σ]"), ("probability", "posterior"), ("accepted", "accepted"),
    ("meaning", "meaning"), ("why", "rejected because"),
]


def resolve_section(resolve: dict | None) -> dict:
    """The DEM stage (``--resolve``) for the report: its verdict beside the screening's, and per
    candidate its DEM refit (chi-square, likelihood ratio, BIC, held-out bins, posterior)."""
    from chutecli.report.html import _num

    if not resolve:
        return {}
    rows = []
    for c in resolve.get("candidates", []):
        lo, hi = c["interval"]
        rows.append({
            "effect": c["effect"], "runs": ", ".join(f"{v:.4g}" for v in c["values_run"]), "emulator": c["emulator"],
            "screening_value": c["screening_value"], "value": c["value"], "interval": f"{lo:.4g} – {hi:.4g}",
            "chi2_baseline": c["chi2_baseline"], "chi2": c["chi2"], "p_value": c["p_value"], "delta_bic": c["delta_bic"],
            "heldout_rmse_before": c["heldout_rmse_before"], "heldout_rmse_after": c["heldout_rmse_after"],
            "probability": c.get("probability"), "accepted": "yes" if c["accepted"] else "no", "meaning": c["meaning"],
            "why": "; ".join(c["rejected_because"]),
        })
    separating = resolve.get("separating_measurement") or {}
    return {
        "verdict": resolve.get("verdict"), "screening_verdict": resolve.get("screening_verdict"),
        "reason": resolve.get("verdict_reason") or resolve.get("note", ""),
        "groups": " | ".join(" or ".join(g) for g in resolve.get("indistinguishable") or []),
        "screening_groups": " | ".join(" or ".join(g) for g in resolve.get("screening_indistinguishable") or []),
        "bins": resolve.get("bins"), "chi2_baseline": _num(resolve.get("chi2_baseline")),
        "head": [h for _, h in RESOLVE_COLUMNS], "rows": [[_num(r[k]) for k, _ in RESOLVE_COLUMNS] for r in rows],
        "separating": separating.get("measurement", ""), "notes": resolve.get("notes", []),
    }


def diagnosis_section(d: Diagnosis, plots: list[Plot], confirmation: dict | None = None) -> dict:
    """What the report template's diagnosis section shows."""
    from chutecli.report.html import _num

    mismatch = [{
        "op": m.operating_point, "zone": m.zone, "quantity": m.quantity,
        "span": f"{_num(m.start)} – {_num(m.end)} {m.unit}", "bins": m.bins,
        "p": _num(m.p_value), "direction": m.direction,
    } for m in d.windows]
    return {
        "verdict": d.verdict,
        "summary": d.summary_lines,
        "probabilities": d.probabilities,
        "baseline": d.baseline,
        "mismatch": mismatch,
        "candidates": {"head": [h for _, h in CANDIDATE_COLUMNS],
                       "rows": [[_num(r[k]) for k, _ in CANDIDATE_COLUMNS] for r in candidate_rows(d)]},
        "plots": plots,
        "notes": d.notes,
        "confirmation": confirmation or {},
        "resolve": resolve_section(d.resolve),
        "tests": f"{len(d.obs)} bins; χ² = {d.chi2_base:.1f} (p = {d.global_p:.3g}); scan p = {d.scan_p:.3g}",
    }


def write_diagnosis(d: Diagnosis, out: Path, plots: list[Plot], confirmation: dict | None = None) -> list[Path]:
    """diagnosis.json, the per-bin and per-candidate tables and the plots."""
    from chutecli.report.outputs import atomic_write

    out.mkdir(parents=True, exist_ok=True)
    files = []
    for p in plots:
        files.append(atomic_write(out / p.file, lambda path, b=p.png: path.write_bytes(b)))
    files.append(write_csv(out / "diagnosis_bins.csv", d.bins_frame()))
    files.append(write_csv(out / "diagnosis_candidates.csv", pd.DataFrame(candidate_rows(d))))
    data = d.as_dict()
    data["confirmation"] = confirmation or None
    data["plots"] = [p.file for p in plots]
    files.append(write_json(out / "diagnosis.json", data))
    return files
