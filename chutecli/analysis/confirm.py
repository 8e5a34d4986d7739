"""Confirm a diagnosis with DEM: the same cases re-run with the fitted effect switched on.

The analytic surrogates chose the effect and its value; this re-runs LIGGGHTS with the
effect in the deck (:attr:`chutecli.analysis.effects.Effect.dem`: air drag as a force on
every particle, friction, rolling, slip, cohesion) and compares the new DEM tables
with the recordings on the same bins and the same error model as the diagnosis.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from chutecli.analysis.diagnosis import Diagnosis, dem_values
from chutecli.analysis.dem_tables import read_dem_results
from chutecli.analysis.effects import EFFECTS
from chutecli.spec.overrides import with_overrides

log = logging.getLogger("chutecli")


def dem_prediction(d: Diagnosis, op: int, dem) -> np.ndarray:
    """A DEM result's values at operating point ``op``'s bins (NaN elsewhere and where it does not reach)."""
    pred = np.full(len(d.obs), np.nan)
    sel = d.obs.op == op
    for (zone, quantity), g in d.obs[sel].groupby(["zone", "quantity"], sort=False):
        values, _ = dem_values(dem, zone, quantity, g.position.to_numpy(float))
        pred[g.index.to_numpy()] = values
    return pred


def _rms(a: np.ndarray) -> float:
    a = a[np.isfinite(a)]
    return float(np.sqrt(np.mean(a**2))) if a.size else float("nan")


def confirm_with_dem(d: Diagnosis, effect: str, value: float, out: Path,
                     run: Callable[[object, Path], None], reduce: Callable[[Path], None]) -> dict:
    """Run DEM of every operating point with ``effect`` at ``value``; before/after per zone.

    ``run(case, directory)`` runs the engine, ``reduce(directory)`` writes its tables
    (injected so the command line chooses the engine profile and progress display).
    Operating points without a DEM baseline get a baseline run too.
    """
    spec = EFFECTS[effect]
    rows, notes = [], []
    for op in d.ops:
        overrides = spec.dem(op.case, value)
        before_dem = op.dem
        if before_dem is None:
            base_dir = out / f"dem_baseline_op{op.index}"
            run(op.case, base_dir)
            reduce(base_dir)
            before_dem = read_dem_results(base_dir)
        directory = out / f"dem_{effect}_op{op.index}"
        case = with_overrides(op.case, overrides, name_suffix=f"+ {effect}")
        run(case, directory)
        reduce(directory)
        after_dem = read_dem_results(directory)
        before = dem_prediction(d, op.index, before_dem)
        after = dem_prediction(d, op.index, after_dem)
        observed = d.obs.observed.to_numpy()
        sigma = d.obs.sigma.to_numpy()
        for zone, g in d.obs[d.obs.op == op.index].groupby("zone", sort=False):
            idx = g.index.to_numpy()
            rows.append({
                "operating_point": op.label, "zone": zone, "directory": str(directory),
                "overrides": {k: v for k, v in overrides.items()},
                "rmse_before": _rms(observed[idx] - before[idx]), "rmse_after": _rms(observed[idx] - after[idx]),
                "z_rms_before": _rms((observed[idx] - before[idx]) / sigma[idx]),
                "z_rms_after": _rms((observed[idx] - after[idx]) / sigma[idx]),
            })
    if spec.dem_note:
        notes.append(f"{effect} in DEM: {spec.dem_note}")
    improved: Optional[bool] = None
    if rows:
        improved = bool(np.nansum([r["z_rms_after"] ** 2 for r in rows]) < np.nansum([r["z_rms_before"] ** 2 for r in rows]))
    return {"effect": effect, "value": value, "rows": rows, "notes": notes, "improved": improved}
