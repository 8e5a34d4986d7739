"""How uncertain each compared bin is: the error model of the diagnosis.

Per bin the residual (recording minus simulation) is judged against

.. math::
    \\sigma^2 = \\sigma_{rec}^2 + \\sigma_{sim}^2 + \\sigma_{floor}^2

* :math:`\\sigma_{rec}` - the recording's standard error of the bin mean: its standard
  deviation over :math:`\\sqrt n` (from the raw tracks when there are tracks); a table
  that gives only min and max (the paper's Table 2) has its standard deviation
  estimated from the range, divided by the expected range of n normal samples
  :math:`d_2(n)` (Blom's approximation, :func:`expected_range`);
* :math:`\\sigma_{sim}` - the simulation's own standard error (DEM: its bin's standard
  deviation over :math:`\\sqrt{n/c}`, with ``c`` = :data:`DEM_SAMPLES_PER_PARTICLE`
  because one particle is seen in consecutive frames; analytic models: 0);
* :math:`\\sigma_{floor}` - rig-to-rig scatter that no count averages away
  (:data:`SPEED_FLOOR_MPS`, :data:`SPEED_FLOOR_SHARE`, :data:`ENVELOPE_FLOOR_M`), so that
  a large count does not make every model "significantly wrong";
* :math:`\\sigma_{model}` - what the baseline simulation itself cannot pin down, per zone
  and per bin position in flow order (entry: the first two bins; exit: the last; interior;
  envelope: within 0.5 m of the pulley or beyond), read from the recorded study
  ``structural_terms.json`` (written by ``benchmarks/structural_uncertainty.py`` from
  ``cases/diagnose/results/structural``): for a DEM baseline the **structural** share (how
  far chute's DEM tables move under mesh facets, liner-layer depth, insertion and time step,
  beyond the seed scatter); for an analytic baseline the **model-form** share (Roberts' and
  the discharge trajectory's own difference from the recorded DEM runs) combined with the
  structural one, so an analytic baseline names an effect only when the data demand more
  than the model's known difference.
"""

from __future__ import annotations

import json
import math
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy import stats

#: Scatter of a bin's mean speed between nominally equal runs of a rig that no count
#: removes: feed-rate fluctuation, belt speed tolerance, the frame a particle is timed
#: over.  0.05 m/s or 2 % of the speed, whichever is larger (the paper's high-speed
#: video at 1000 fps resolves a 5 mm pellet moved over ~5 frames to about this).
SPEED_FLOOR_MPS = 0.05
SPEED_FLOOR_SHARE = 0.02
#: A trajectory envelope read off a grid behind the stream: half a 10 mm grid cell
#: plus the stream edge's own flutter.
ENVELOPE_FLOOR_M = 0.01
#: The envelope's width (upper minus lower limit) between set-ups that differ only in how
#: the stream is fed: 59 mm between a stream dropped onto the belt and one inserted on it
#: (smoke-scale hoodless runs, 10 mm spheres, docs/observation-model.md; feed belts of 0.9 and
#: 1.5 m differ by 7 mm).  Width is not a shift: this keeps a feed difference from reading
#: as missing physics.  A smoke-scale measurement: a rig's own value is not known.
ENVELOPE_WIDTH_FLOOR_M = 0.06
#: DEM bins count one particle in several consecutive frames (a 5 deg bin on a 0.66 m
#: hood is ~2.3 dump intervals long at 2.5 m/s and 10 ms): samples are not independent.
DEM_SAMPLES_PER_PARTICLE = 3.0


def expected_range(n) -> np.ndarray:
    """Expected range of n standard normal samples, d2(n) [-].

    Blom's approximation to the expected maximum, :math:`2\\Phi^{-1}((n - 0.375)/(n + 0.25))`,
    within 5 % of the tabulated d2 for n >= 2 and 1.5 % for n >= 5 (d2(2) = 1.128, d2(10) = 3.078,
    d2(25) = 3.931).

    Examples
    --------
    Ten samples: the approximation is 0.5 % above the tabulated d2(10) = 3.078.

    >>> round(float(expected_range(10)), 3)
    3.093
    """
    n = np.asarray(n, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.where(n >= 2, 2.0 * stats.norm.ppf((n - 0.375) / (n + 0.25)), np.nan)


def recorded_speed_se(v_std, v_min, v_max, n) -> tuple[np.ndarray, np.ndarray]:
    """Standard error of recorded bin means [m/s] and its source per bin.

    Uses ``v_std`` where given, else (max - min) / d2(n); NaN where neither is known
    or n < 2 (the floor then carries the bin alone).
    """
    v_std, v_min, v_max, n = (np.asarray(a, dtype=float) for a in (v_std, v_min, v_max, n))
    std_known = np.isfinite(v_std)
    from_range = (v_max - v_min) / expected_range(n)
    s = np.where(std_known, v_std, from_range)
    source = np.where(std_known, "v_std", np.where(np.isfinite(from_range), "range/d2(n)", "none"))
    with np.errstate(invalid="ignore", divide="ignore"):
        se = np.where(n >= 2, s / np.sqrt(n), np.nan)
    return se, source


def dem_speed_se(v_std, n) -> np.ndarray:
    """Standard error of a DEM bin mean [m/s] (correlated frames discounted)."""
    v_std, n = np.asarray(v_std, dtype=float), np.asarray(n, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, v_std / np.sqrt(np.maximum(n / DEM_SAMPLES_PER_PARTICLE, 1.0)), np.nan)


def speed_floor(v) -> np.ndarray:
    """Rig-to-rig floor on a bin mean speed [m/s]."""
    return np.maximum(SPEED_FLOOR_MPS, SPEED_FLOOR_SHARE * np.abs(np.asarray(v, dtype=float)))


def total_sigma(se_rec, se_sim, floor, se_model=0.0) -> np.ndarray:
    """Combined standard deviation of a residual [same unit]; missing parts count as 0."""
    parts = [np.nan_to_num(np.asarray(a, dtype=float), nan=0.0) for a in (se_rec, se_sim, floor, se_model)]
    return np.sqrt(sum(p**2 for p in parts))


# ------------------------------------------------------- the baseline's own uncertainty
#: The recorded study the model terms are read from (package data).
STRUCTURAL_TERMS = Path(__file__).with_name("structural_terms.json")
#: Envelope positions up to this distance from the pulley are the ``near`` class [m].
ENVELOPE_NEAR_M = 0.5


@lru_cache(maxsize=1)
def _recorded_terms() -> dict:
    return json.loads(STRUCTURAL_TERMS.read_text())


#: Terms a held-out study put in place of the recorded ones (:func:`terms_in_place`).
_TERMS_IN_PLACE: list[dict] = []


def structural_terms() -> dict:
    """The recorded structural and model-form shares (see the module docstring)."""
    return _TERMS_IN_PLACE[-1] if _TERMS_IN_PLACE else _recorded_terms()


@contextmanager
def terms_in_place(terms: dict):
    """Diagnose with ``terms`` (the layout of ``structural_terms.json``) instead of the recorded
    ones while the block runs: a held-out study judges nulls with terms measured without them
    (``benchmarks/roberts_nulls.py``)."""
    _TERMS_IN_PLACE.append(terms)
    try:
        yield terms
    finally:
        _TERMS_IN_PLACE.pop()


def position_classes(zone: str, positions) -> np.ndarray:
    """Class of each bin of one zone's sequence, given in flow order: ``entry`` (first two),
    ``exit`` (last), ``interior``; an envelope by distance (``near``/``far``)."""
    positions = np.asarray(positions, dtype=float)
    if zone == "trajectory":
        return np.where(positions <= ENVELOPE_NEAR_M, "near", "far")
    n = positions.size
    out = np.full(n, "interior", dtype=object)
    out[: min(2, n)] = "entry"
    if n > 2:
        out[-1] = "exit"
    return out.astype(str)


def _share(table: dict, key: str, cls: str) -> float:
    """A class's share; a class the study did not see gets the zone's largest (conservative)."""
    zone = table.get(key, {})
    value = zone.get(cls, math.nan)
    if value is None or not math.isfinite(value):
        known = [v for v in zone.values() if v is not None and math.isfinite(v)]
        value = max(known) if known else 0.0
    return float(value)


def _split_share(part: str, key: str, cls: str) -> float:
    """One part (``correlated``/``independent``) of a class's model-form share; without the split
    in the recorded study, the whole share is taken as ``independent`` (the per-bin term of old)."""
    mf = structural_terms()["model_form"]
    split = mf.get("split")
    if split is None:
        return _share(mf["zones"], key, cls) if part == "independent" else 0.0
    return _share({z: {c: v.get(part, math.nan) for c, v in cl.items()} for z, cl in split.items()}, key, cls)


def model_sigma(zone: str, quantity: str, classes, values, baseline: str) -> np.ndarray:
    """The baseline's own standard uncertainty per bin [m/s or m], the part independent from bin
    to bin: structural for ``"DEM"``; for an analytic baseline also the model-form scatter about
    its class's shared offset (that offset: :func:`model_form_modes`), in quadrature."""
    terms = structural_terms()
    key = zone if zone != "trajectory" else f"trajectory_{quantity}"
    values = np.abs(np.asarray(values, dtype=float))
    scale = values if zone != "trajectory" else np.ones_like(values)
    share = np.array([_share(terms["structural"]["zones"], key, c) for c in classes])
    total = (share * scale) ** 2
    if baseline != "DEM":
        total += (np.array([_split_share("independent", key, c) for c in classes]) * scale) ** 2
    return np.sqrt(total)


def model_form_modes(zone: str, quantity: str, classes, values) -> dict[str, np.ndarray]:
    """An analytic baseline's model-form offsets: class -> one-sigma displacement of every bin of
    that class [m/s or m], the same share for all of them (0 on the other bins): Roberts' (or the
    trajectory's) difference from DEM moves a class's bins together (structural_terms.json,
    ``model_form.split``)."""
    key = zone if zone != "trajectory" else f"trajectory_{quantity}"
    classes = np.asarray(classes, dtype=str)
    values = np.abs(np.asarray(values, dtype=float))
    scale = values if zone != "trajectory" else np.ones_like(values)
    out = {}
    for cls in dict.fromkeys(classes.tolist()):
        share = _split_share("correlated", key, cls)
        if share > 0:
            out[cls] = np.where(classes == cls, share * scale, 0.0)
    return out


# ---------------------------------------------------- the set-up term (correlated)
#: The launch-state modes of the set-up term: name -> (key in structural_terms.json, unit).
SETUP_MODES = {"launch_speed": ("launch_speed_share", "share of the launch speed"),
               "launch_angle": ("launch_angle_deg", "deg")}


def setup_sigmas() -> dict[str, float]:
    """Standard uncertainty of the free stream's launch state under set-ups the recordings cannot
    pin down (how the stream is fed: insertion, feed length; mesh, time step), per mode of
    :data:`SETUP_MODES` [share, deg]; 0 where the recorded study has none.

    Unlike the per-bin shares this moves every station of a centre line *together*: one launch
    for the whole throw.  Measured by ``benchmarks/structural_uncertainty.py`` from the DEM
    runs' launch velocity (``summary.json`` ``launch``) with the seed scatter removed."""
    setup = structural_terms().get("structural", {}).get("setup", {})
    out = {}
    for mode, (key, _unit) in SETUP_MODES.items():
        value = setup.get(key, 0.0)
        out[mode] = float(value) if value is not None and math.isfinite(value) else 0.0
    return out


def correlated_chi_square(z: np.ndarray, modes: list[tuple[np.ndarray, np.ndarray]],
                          mask: np.ndarray | None = None, uncovered: float = 25.0) -> float:
    """Chi-square of standardised residuals whose covariance is :math:`I + \\sum_g U_g U_g^T`.

    Parameters
    ----------
    z : standardised residuals (residual / per-bin sigma) of every bin [-]; NaN where the model
        does not reach (each such bin adds ``uncovered``)
    modes : (bin indices, U) per correlated group: U (bins x k) holds each mode's one-sigma
        displacement at those bins divided by their sigma [-] (the set-up term)
    mask : bins to count (default all)

    Notes
    -----
    Woodbury's identity, :math:`z^T (I + U U^T)^{-1} z = z^T z - b^T (I + U^T U)^{-1} b` with
    :math:`b = U^T z`, per group over its finite, counted bins: the exact Gaussian chi-square with
    the modes' amplitudes marginalised (each N(0, 1)); with no modes it is the plain sum of squares.
    """
    z = np.asarray(z, dtype=float)
    use = np.ones(z.size, bool) if mask is None else np.asarray(mask, bool)
    finite = np.isfinite(z)
    chi2 = float(np.sum(np.where(finite, z, 0.0)[use & finite] ** 2)) + uncovered * int(np.sum(use & ~finite))
    for idx, u in modes:
        keep = use[idx] & finite[idx]
        if not keep.any():
            continue
        uk, zk = u[keep], z[idx][keep]
        b = uk.T @ zk
        chi2 -= float(b @ np.linalg.solve(np.eye(uk.shape[1]) + uk.T @ uk, b))
    return chi2
