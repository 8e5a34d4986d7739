"""Line every method up with the rig's recordings, zone by zone, and score it.

A *method* is anything that predicts the recorded quantity: Roberts' model (the case as
written and any constant-μ_E variant), a DEM run (its velocity-by-angle tables and free
stream envelope) and, in the trajectory zone, every discharge-trajectory method (lower
stream against the envelope's ``z_lower_m``, upper stream against ``z_upper_m``).

Alignment is always on the recording's own abscissa: its bins' angles (hood, spoon) or
its x stations (trajectory).  A model is interpolated there and never extrapolated
(:func:`model_at`); bins the model does not reach are left out of every figure.

Figures per (zone, recording, method):

* ``rmse`` and ``bias`` (model − recorded, mean) over the aligned bins;
* ``exit_error_pct``: at the recording's last bin in flow order (towards decreasing θ on
  the hood, increasing θ on the spoon), as the paper's exit velocity is Table 2's 0 deg
  row (its +8.8 % for Roberts with μ_E = 0.303 and +6.7 % for DEM test 2);
* ``share_inside_min_max``: share of bins where the model lies inside the recording's
  min–max band (trajectory: inside ``z_lower_m``..``z_upper_m``);
* standardised residuals ``z = (model − v_avg) / (s / sqrt(n))`` where the recording has a
  count ``n`` and a spread ``s``: ``v_std_mps`` if given, else the range-based estimate
  ``s = (v_max − v_min) / 4`` (a min–max range spans about four standard deviations for
  the 10–30 samples per bin of Table 2).  ``spread_source`` says which one was used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
import pandas as pd

from chutecli.analysis.binning import bin_tracks
from chutecli.tables import Envelope, Tracks, VelocityTable

#: Divisor of the min–max range when a recording gives no standard deviation.
RANGE_TO_STD = 4.0

#: Keys of :func:`chutecli.analysis.compare.profile_errors` (the analytic commands' summary).
PROFILE_ERROR_KEYS = (
    "bins", "bias_mps", "rmse_mps", "exit_theta_deg", "exit_recorded_mps", "exit_model_mps", "exit_error_pct",
    "share_inside_min_max",
)


def model_at(theta_model_deg, v_model_mps, theta_deg) -> np.ndarray:
    """Model values interpolated at the given abscissae; NaN outside the modelled range."""
    th = np.asarray(theta_model_deg, dtype=float).ravel()
    v = np.asarray(v_model_mps, dtype=float).ravel()
    ok = np.isfinite(th) & np.isfinite(v)
    th, v = th[ok], v[ok]
    order = np.argsort(th, kind="stable")
    th, v = th[order], v[order]
    q = np.asarray(theta_deg, dtype=float)
    if th.size == 0:
        return np.full(q.shape, np.nan)
    out = np.interp(q, th, v)
    return np.where((q >= th[0] - 1e-9) & (q <= th[-1] + 1e-9), out, np.nan)


def spread(table: VelocityTable) -> tuple[np.ndarray, np.ndarray]:
    """Per-bin spread of a recording [m/s] and where it comes from ("v_std", "range/4" or "")."""
    std = table.v_std_mps
    rng = (table.v_max_mps - table.v_min_mps) / RANGE_TO_STD
    use_std = np.isfinite(std)
    use_rng = ~use_std & np.isfinite(rng)
    s = np.where(use_std, std, np.where(use_rng, rng, np.nan))
    source = np.where(use_std, "v_std", np.where(use_rng, f"range/{RANGE_TO_STD:g}", ""))
    return s, source


def align_velocity(theta_model_deg, v_model_mps, table: VelocityTable) -> pd.DataFrame:
    """One row per recorded bin with an average: recorded, model, residual, standardised residual."""
    ok = table.valid
    s, source = spread(table)
    theta = table.theta_deg[ok]
    frame = pd.DataFrame({
        "theta_deg": theta,
        "v_avg_mps": table.v_avg_mps[ok],
        "v_min_mps": table.v_min_mps[ok],
        "v_max_mps": table.v_max_mps[ok],
        "n": table.n[ok],
        "spread_mps": s[ok],
        "spread_source": source[ok],
        "v_model_mps": model_at(theta_model_deg, v_model_mps, theta),
    })
    frame["residual_mps"] = frame.v_model_mps - frame.v_avg_mps
    se = frame.spread_mps / np.sqrt(frame.n.where(frame.n > 0))
    frame["standard_error_mps"] = se
    frame["z"] = np.where(se > 0, frame.residual_mps / se, np.nan)
    frame["inside_min_max"] = (frame.v_model_mps >= frame.v_min_mps) & (frame.v_model_mps <= frame.v_max_mps)
    return frame


def velocity_metrics(aligned: pd.DataFrame, zone: str) -> dict:
    """RMSE, bias, exit error, share inside the min–max band and standardised residuals."""
    both = aligned[np.isfinite(aligned.v_model_mps)]
    if both.empty:
        return {"bins": 0}
    res = both.residual_mps.to_numpy()
    theta = both.theta_deg.to_numpy()
    i_exit = int(np.argmin(theta) if zone == "hood" else np.argmax(theta))
    rec_exit = float(both.v_avg_mps.iloc[i_exit])
    mod_exit = float(both.v_model_mps.iloc[i_exit])
    band = np.isfinite(both.v_min_mps) & np.isfinite(both.v_max_mps)
    inside = both.inside_min_max[band].to_numpy()
    z = both.z.to_numpy()
    z = z[np.isfinite(z)]
    sources = sorted({s for s in both.spread_source[np.isfinite(both.z)] if s})
    return {
        "bins": int(len(both)),
        "bias_mps": float(res.mean()),
        "rmse_mps": float(math.sqrt(np.mean(res**2))),
        "exit_theta_deg": float(theta[i_exit]),
        "exit_recorded_mps": rec_exit,
        "exit_model_mps": mod_exit,
        "exit_error_pct": 100.0 * (mod_exit - rec_exit) / rec_exit,
        "share_inside_min_max": float(inside.mean()) if inside.size else None,
        "z_bins": int(z.size),
        "z_rms": float(math.sqrt(np.mean(z**2))) if z.size else None,
        "z_max_abs": float(np.max(np.abs(z))) if z.size else None,
        "share_abs_z_below_2": float(np.mean(np.abs(z) < 2.0)) if z.size else None,
        "spread_source": "+".join(sources) if sources else None,
    }


#: Envelope quantities compared, by stream name: the two limits and, separately, the centre
#: line (a shift: slip, drag) and the width (the feed, the reading).
ENVELOPE_STREAMS = {"lower": "z_lower", "upper": "z_upper", "centre": "z_centre", "width": "z_width"}


def align_envelope(x_model_m, z_model_m, env: Envelope, stream: str) -> pd.DataFrame:
    """One row per recorded x station: the model stream's z (or width) against the envelope's."""
    from chutecli.analysis.observe import envelope_quantities

    limit = envelope_quantities(env)[ENVELOPE_STREAMS[stream]][1]
    frame = pd.DataFrame({
        "x_m": env.x_m,
        "z_lower_m": env.z_lower_m,
        "z_upper_m": env.z_upper_m,
        "z_recorded_m": limit,
        "z_model_m": model_at(x_model_m, z_model_m, env.x_m),
    })
    frame["residual_m"] = frame.z_model_m - frame.z_recorded_m
    frame["inside_min_max"] = (frame.z_model_m >= frame.z_lower_m) & (frame.z_model_m <= frame.z_upper_m)
    if stream == "width":
        frame["inside_min_max"] = np.nan
    return frame


def envelope_metrics(aligned: pd.DataFrame) -> dict:
    both = aligned[np.isfinite(aligned.z_model_m)]
    if both.empty:
        return {"bins": 0}
    res = both.residual_m.to_numpy()
    last = int(np.argmax(both.x_m.to_numpy()))
    return {
        "bins": int(len(both)),
        "bias_m": float(res.mean()),
        "rmse_m": float(math.sqrt(np.mean(res**2))),
        "last_x_m": float(both.x_m.iloc[last]),
        "last_error_m": float(res[last]),
        "share_inside_min_max": float(both.inside_min_max.mean()) if both.inside_min_max.notna().all() else None,
    }


# ------------------------------------------------------------------ recordings
@dataclass(frozen=True)
class RecordedTable:
    """A recording ready to compare: a velocity table (tracks binned) or an envelope."""

    zone: str
    label: str
    file: str
    data: object  # VelocityTable | Envelope
    binned_from_tracks: bool = False
    #: How the recording was taken (:data:`chutecli.spec.model.RecordingMethod`); the
    #: simulation is read the same way (:mod:`chutecli.analysis.observe`).
    method: object = None


def recorded_tables(case, recordings) -> tuple[list[RecordedTable], list[str]]:
    """Every recording of the case as a comparable table, and notes on those left out.

    Raw tracks on a hood or spoon are binned with :func:`~chutecli.analysis.binning.bin_tracks`
    (the code that bins DEM speeds), on the arc's own centre.
    """
    out: list[RecordedTable] = []
    notes: list[str] = []
    for rec in recordings:
        data = rec.data
        if isinstance(data, Tracks):
            if rec.zone not in ("hood", "spoon"):
                notes.append(f"{rec.label}: raw tracks in zone {rec.zone!r} are not compared (no envelope is built from tracks)")
                continue
            arc = getattr(case, rec.zone)
            data = bin_tracks(rec.zone, arc.centre_m, data, theta_range_deg=(arc.theta_start_deg, arc.theta_end_deg))
            out.append(RecordedTable(rec.zone, rec.label, str(rec.path), data, True, recording_method(rec, data)))
        else:
            out.append(RecordedTable(rec.zone, rec.label, str(rec.path), data, method=recording_method(rec, data)))
    return out, notes


def recording_method(rec, data):
    """The method a loaded recording was taken by (its own, else the default of its table type)."""
    from chutecli.analysis.observe import default_method

    method = getattr(rec, "method", None)
    if method is not None:
        return method
    return default_method("raw_tracks" if isinstance(rec.data, Tracks) else
                          "grid_envelope" if isinstance(data, Envelope) else "tracked_particles")


# ------------------------------------------------------------------ one case
@dataclass
class MethodProfile:
    """A method's prediction, in the shapes the recordings have."""

    name: str
    kind: str  # "roberts", "dem" or "trajectory"
    velocity: dict = field(default_factory=dict)  # zone -> (theta_deg, v_mps)
    streams: dict = field(default_factory=dict)  # "lower"/"upper" -> (x_m, z_m)


def _stream_profiles(x, lower, upper) -> dict:
    return {"lower": (x, lower), "upper": (x, upper), "centre": (x, 0.5 * (lower + upper)), "width": (x, upper - lower)}


def roberts_profile(name: str, flow, methods: Optional[dict] = None) -> MethodProfile:
    """Roberts' speeds, read as each zone was recorded when ``methods`` (zone -> method) says how."""
    from chutecli.analysis.observe import observe_speed_stream

    velocity = {}
    for z in flow.zones:
        method = (methods or {}).get(z.zone)
        if method is not None and method.kind != "grid_envelope":
            velocity[z.zone] = observe_speed_stream(method, z.zone, z.theta_deg, z.v_mps).profile("speed")
        else:
            velocity[z.zone] = (z.theta_deg, z.v_mps)
    return MethodProfile(name, "roberts", velocity)


def dem_profile(name: str, tables: dict, envelope: Optional[Envelope], dem=None, methods: Optional[dict] = None,
                notes: Optional[list] = None) -> MethodProfile:
    """A DEM result's profile; read as each zone was recorded when it kept its dumps (``dem``, ``methods``)."""
    from chutecli.analysis.observe import observe_dem_tables

    velocity, streams = {}, {}
    for zone, t in tables.items():
        ok = t.valid & (t.n > 0)
        velocity[zone] = (t.theta_deg[ok], t.v_avg_mps[ok])
    if envelope is not None:
        streams = _stream_profiles(envelope.x_m, envelope.z_lower_m, envelope.z_upper_m)
    read_as = set()
    for zone, method in (methods or {}).items():
        if dem is None or method is None:
            continue
        observed, note = observe_dem_tables(method, zone, dem)
        if observed is None:
            if notes is not None and note not in notes:
                notes.append(note)
            continue
        read_as.add(method.kind)
        if zone == "trajectory":
            x, lower = observed.profile("z_lower")
            upper = observed.profile("z_upper")[1]
            streams = _stream_profiles(x, lower, upper)
        else:
            velocity[zone] = observed.profile("speed")
    label = f"{name}, read as recorded" if read_as else name
    return MethodProfile(label, "dem", velocity, streams)


def trajectory_profiles(study, methods: Optional[dict] = None) -> list[MethodProfile]:
    """Every applicable trajectory method; its lines read off the grid when the trajectory was recorded so."""
    from chutecli.analysis.observe import stream_reading

    method = (methods or {}).get("trajectory")
    out = []
    for res in study.methods.values():
        if not res.applicable:
            continue
        streams = {s: res.paths[s] for s in ("lower", "upper") if s in res.paths}
        if len(streams) == 2:
            x = np.asarray(streams["lower"][0], float)
            upper = model_at(streams["upper"][0], streams["upper"][1], x)
            reading = stream_reading(method, study.case, x, np.asarray(streams["lower"][1], float), upper)
            streams = _stream_profiles(x, reading["z_lower"][0], reading["z_upper"][0])
        out.append(MethodProfile(res.label, "trajectory", {}, streams))
    return out


@dataclass
class CaseComparison:
    """Every method against every recording of one case."""

    case_name: str
    rows: list[dict]  # one per (zone, recording, method, stream): the error table
    bins: dict  # (zone, recording, method, stream) -> aligned per-bin frame
    notes: list[str]

    def table(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows)

    def bins_frame(self) -> pd.DataFrame:
        frames = []
        for (zone, rec, method, stream), f in self.bins.items():
            f = f.copy()
            f.insert(0, "stream", stream)
            f.insert(0, "method", method)
            f.insert(0, "recording", rec)
            f.insert(0, "zone", zone)
            frames.append(f)
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def compare_case(case_name: str, recorded: list[RecordedTable], methods: list[MethodProfile],
                 notes: Optional[list[str]] = None) -> CaseComparison:
    rows, bins = [], {}
    notes = list(notes or [])
    for rec in recorded:
        for m in methods:
            if isinstance(rec.data, VelocityTable):
                if rec.zone not in m.velocity:
                    continue
                th, v = m.velocity[rec.zone]
                aligned = align_velocity(th, v, rec.data)
                metrics = velocity_metrics(aligned, rec.zone)
                key = (rec.zone, rec.label, m.name, "")
                rows.append({"case": case_name, "zone": rec.zone, "recording": rec.label, "method": m.name,
                             "kind": m.kind, "stream": "", **metrics})
                bins[key] = aligned
            elif isinstance(rec.data, Envelope):
                for stream in ENVELOPE_STREAMS:
                    if stream not in m.streams:
                        continue
                    x, z = m.streams[stream]
                    aligned = align_envelope(x, z, rec.data, stream)
                    metrics = envelope_metrics(aligned)
                    rows.append({"case": case_name, "zone": rec.zone, "recording": rec.label, "method": m.name,
                                 "kind": m.kind, "stream": stream, **metrics})
                    bins[(rec.zone, rec.label, m.name, stream)] = aligned
    for row in rows:
        if row.get("bins") == 0:
            notes.append(f"{row['method']} does not reach the bins of {row['recording']} ({row['zone']})")
    return CaseComparison(case_name, rows, bins, notes)


#: Columns of the error tables, in reading order, with their headings.
ERROR_COLUMNS = {
    "velocity": [
        ("method", "method"), ("bins", "bins"), ("rmse_mps", "RMSE [m/s]"), ("bias_mps", "bias [m/s]"),
        ("exit_theta_deg", "exit θ [deg]"), ("exit_recorded_mps", "exit recorded [m/s]"),
        ("exit_model_mps", "exit model [m/s]"), ("exit_error_pct", "exit error [%]"),
        ("share_inside_min_max", "inside min–max"), ("z_rms", "RMS z"), ("z_max_abs", "max |z|"),
        ("share_abs_z_below_2", "|z| < 2"), ("spread_source", "spread"),
    ],
    "trajectory": [
        ("method", "method"), ("stream", "stream"), ("bins", "x stations"), ("rmse_m", "RMSE [m]"),
        ("bias_m", "bias [m]"), ("last_x_m", "last x [m]"), ("last_error_m", "error at last x [m]"),
        ("share_inside_min_max", "inside envelope"),
    ],
}


# ------------------------------------------------------------------ one operating point, every method
@dataclass
class OperatingPointComparison:
    """One case at its operating point: the predictions of every method and their scores."""

    index: int
    case: object  # Case
    recordings: list
    recorded: list[RecordedTable]
    flows: dict  # Roberts variant label -> TransferFlow (the case as written first)
    study: object  # TrajectoryStudy
    dem: object = None  # DemTables or None
    particles: object = None  # (x, z, source) of the DEM's last frame, or None
    comparison: CaseComparison = None  # type: ignore[assignment]

    @property
    def default_flow(self):
        return next(iter(self.flows.values()))


def roberts_label(case, mu_e: Optional[float] = None) -> str:
    if mu_e is not None:
        return f"Roberts, μE = {mu_e:g}"
    mu = case.chute_flow.equivalent_friction
    return f"Roberts, μE = {mu:g} (case)" if mu is not None else "Roberts, μE by eq. 1 (case)"


def with_equivalent_friction(case, mu_e: float):
    """A copy of the case with a constant equivalent friction (its source path kept)."""
    return case.model_copy(update={"chute_flow": case.chute_flow.model_copy(update={"equivalent_friction": float(mu_e)})})


def compare_operating_point(index: int, case, recordings, mu_e_values=(), dem=None) -> OperatingPointComparison:
    """Run Roberts (the case and each μ_E variant) and the trajectory study; score them and the DEM."""
    from chutecli.analysis.dem_tables import last_particles
    from chutecli.predict.trajectory import study_trajectories
    from chutecli.predict.transfer import predict_flow

    recorded, notes = recorded_tables(case, recordings)
    methods: dict = {}
    for rec in recorded:
        methods.setdefault(rec.zone, rec.method)
    flows = {}
    if case.hood is not None or case.spoon is not None:
        flows[roberts_label(case)] = predict_flow(case, recordings=recordings)
        for mu in mu_e_values:
            label = roberts_label(case, mu)
            if label not in flows:
                flows[label] = predict_flow(with_equivalent_friction(case, mu), recordings=recordings)
    study = study_trajectories(case, recordings=recordings)
    profiles = [roberts_profile(label, f, methods) for label, f in flows.items()]
    particles = None
    if dem is not None:
        profiles.append(dem_profile(dem.label, dem.tables, dem.envelope, dem, methods, notes))
        particles = last_particles(dem.directory, dem.manifest)
    profiles += trajectory_profiles(study, methods)
    comparison = compare_case(case.name, recorded, profiles, notes)
    return OperatingPointComparison(index, case, recordings, recorded, flows, study, dem, particles, comparison)
