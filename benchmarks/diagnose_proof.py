"""The proof of ``chute diagnose`` on concealed effects (issues 5 and 10) - long, not part of ``make test``.

    python benchmarks/diagnose_proof.py [--cases CASE ...] [--effects NAME ...] [--seeds 3] [--nulls 5]
                                        [--null-dem-runs N] [--strength NAME=VALUE ...] [--jobs 1] [--fresh]
                                        [--strength-scales 0.5 1.0] [--truth-decks mesh timestep insertion]
                                        [--resolve [--resolve-top 3] [--resolve-points 2]] [--synth-only] [--only-made]
                                        [--first-seed K] [--first-null K] [--reuse-diagnoses]
                                        [--merge-runs RUNS_CSV ...]

Issue 10's hard version: ``--truth-decks`` makes every synthetic recording with a *perturbed*
deck (:data:`TRUTH_DECKS`: coarser mesh facets, half the time step, a longer feed belt after
insertion - the ``dem.*`` keys the case already has), cycled over the seeds, while the baseline
stays the case as written, so truth and baseline never share a deck (``own`` is the unperturbed
deck).  ``--strength-scales`` runs every effect at several strengths (the value moved from the
effect's null by that share of :data:`STRENGTHS`).  ``--resolve`` diagnoses with the DEM stage;
the screening verdict of the same diagnosis is scored too.  proof.md then adds a **power curve**
per effect (share named exactly, Wilson 95 %, against the strength and the DEM signal in error
floors), the **80 % strength** (the lowest strength named in at least 80 % of its runs, or "not
reached"), the confusion matrices of the resolve stage and of the screening, and the false-alarm
rate of each with its Wilson interval.

A proof too large for one sitting is made in pieces: ``--first-seed``/``--first-null`` add seeds
or nulls on top of an earlier run's (each effect x strength x seed has its own folder, named by
the strength scale and seed only), ``--synth-only`` makes the DEM runs, ``--only-made
--reuse-diagnoses`` scores what exists without diagnosing (and with ``--resolve`` running DEM)
again, and ``--merge-runs`` scores an earlier proof's ``runs.csv`` rows with the new ones when
their DEM folders are gone.

For each case of the proof (default: ``cases/diagnose/smoke_transfer*.yaml``):

1. one baseline DEM run of the case as written (``chute dem run`` + ``chute dem analyse``)
   into ``out/diagnose_proof/<case>/base``: the simulation ``chute diagnose`` compares with;
2. for every effect of :data:`chutecli.analysis.effects.EFFECTS` at the strength of
   :data:`STRENGTHS` and every seed 1..``--seeds``: ``chute synth CASE --effect NAME=VALUE
   --seed K`` (a DEM run with the effect switched on, sampled the way the rig records);
   and ``--nulls`` nulls (no effect, seeds 101, 102, ...: only the DEM insertion and the
   sampling differ from the baseline).  ``--null-dem-runs M`` (< nulls) makes the nulls
   beyond the first M resample those M DEM runs with their own seeds (``--dem-from``):
   cheaper, but such nulls share a DEM realisation and test the sampling more than the DEM
   scatter;
3. ``chute diagnose <synth>/case.yaml --dem <base> --out <synth>/diagnosis`` on each, read
   back from ``diagnosis.json`` (``verdict``: an effect, ``none`` or ``ambiguous``;
   ``candidates``: ``effect``, ``value``, ``interval``, ``range``, ``delta_bic``;
   ``indistinguishable``: groups of effect names).  The runner never reads the synth
   folder's sealed truth.json for the diagnosis - only to score it afterwards.

Writes to ``out/diagnose_proof/``: ``runs.csv`` (one row per synthetic recording: truth,
concealed value, seed, verdict, ambiguous group, recovered value with its interval, wall
times), ``confusion.csv`` (true effect x verdict counts; ``ambiguous`` counted in total and
by whether the truth is inside the ambiguous group), ``summary.json`` (false-alarm rate of
the nulls with a Wilson 95 % interval, wall times) and ``proof.md`` (the tables for the
README, also printed).  DEM runs already complete in ``out/diagnose_proof`` are reused
unless ``--fresh``; the diagnoses are always run again.  Each LIGGGHTS run uses one
process; ``--jobs`` runs that many at once (the machine has 2 cores shared with other work).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Iterable, Optional, Sequence

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

OUT = ROOT / "out" / "diagnose_proof"
CHUTE = [sys.executable, "-m", "chutecli", "-q"]
DEFAULT_CASES = ("cases/diagnose/smoke_transfer.yaml", "cases/diagnose/smoke_transfer_10tph.yaml")
NULL_SEED_BASE = 100  # nulls use seeds 101, 102, ...: never an effect run's insertion seed
VERDICTS_EXTRA = ("none", "ambiguous", "ambiguous (truth in group)", "unexplained", "failed")
#: Perturbed decks the truth can be made with (dem.* overrides of the case; "own": none).  The
#: same factors as benchmarks/structural_uncertainty.py measures.
TRUTH_DECKS: dict[str, Callable] = {
    "own": lambda case: {},
    "mesh": lambda case: {"dem.chord_tolerance": 0.25, "dem.max_facet_deg": 4.0},
    "timestep": lambda case: {"dem.timestep_fraction": 0.5 * case.dem.timestep_fraction},
    "insertion": lambda case: {"dem.feed_length_m": 2.0 * case.dem.feed_length_m},
}


def _cohesion(case) -> float:
    from chutecli.analysis.effects import EFFECTS

    return 0.25 * EFFECTS["cohesion"].physical_range(case)[1]


#: One plausible strength per effect (a function of the case where the effect's scale is).
STRENGTHS: dict[str, Callable] = {
    # the bench (sphericity-based) terminal velocity 6.675 m/s at face value: the drag the
    # paper's conclusions suspect, acting on a single pellet in still air
    "air_drag": lambda case: 1.0,
    # 0.282 -> 0.367 (15.75 -> 20.1 deg): inside the +-5 deg a liner's wall friction scatters
    # by between samples and tests; the size of gap the paper's mu_E = 0.551 fit points to
    "wall_friction": lambda case: 1.3,
    # 70 % of the particles roll instead of the case's 20 %: the mirror of the paper's
    # thin-stream observation (30 % roll), a round hard pellet; large on purpose, as the
    # paper calls restraint the parameter with the most impact
    "rolling_resistance": lambda case: 0.3,
    # 10 % slip of the burden on the belt at discharge: inside the 0-15 % range, enough to
    # move the throw by a few mm at the hood and the impact speed by 0.2 m/s
    "belt_slip": lambda case: 0.9,
    # a quarter of the physical range's upper end (half the burden's weight per area):
    # a damp, slightly sticky pellet, well short of one that would not leave the belt
    "cohesion": _cohesion,
    # K_v 2.5 x the case's (0.4 -> 1.0; DEM: 2.5 x the feed): inside the 0.2-1.2 range rather
    # than on its end, so that a correct recovery is not confused with a fit stuck at a bound
    "stream_depth": lambda case: 2.5 * case.chute_flow.k_v,
}


@dataclass
class Job:
    """One synthetic recording of the proof and its diagnosis."""

    case: str
    truth: str  # an effect name or "none"
    value: Optional[float]
    seed: int
    out: Path
    dem_from: Optional[Path] = None
    #: the case file synth runs (a perturbed deck of ``case``), None: ``case`` itself
    truth_case: Optional[str] = None
    deck: str = "own"
    strength_scale: float = 1.0
    synth_wall_s: Optional[float] = None
    dem_wall_s: Optional[float] = None
    diagnose_wall_s: Optional[float] = None
    error: Optional[str] = None


@dataclass
class Record:
    """What the diagnosis said about one synthetic recording, scored against its truth."""

    case: str
    truth: str
    verdict: str  # an effect name, "none", "ambiguous", "unexplained" or "failed"
    group: Optional[list[str]] = None  # the ambiguous group (containing the truth, if one does)
    value: Optional[float] = None  # the concealed value
    seed: Optional[int] = None
    recovered: Optional[float] = None
    interval: Optional[list[float]] = None
    delta_bic: Optional[float] = None
    dem_reused: bool = False
    synth_wall_s: Optional[float] = None
    dem_wall_s: Optional[float] = None
    diagnose_wall_s: Optional[float] = None
    error: Optional[str] = None
    #: how much the concealed effect changed the DEM's own tables against the baseline run,
    #: RMS over the bins in units of the diagnosis' error floor (what there was to find)
    signal_floors: Optional[float] = None
    deck: str = "own"
    strength_scale: float = 1.0
    #: the screening's verdict and group when the verdict came from --resolve
    screening_verdict: Optional[str] = None
    screening_group: Optional[list[str]] = None

    @property
    def truth_in_group(self) -> bool:
        return self.verdict == "ambiguous" and bool(self.group) and self.truth in self.group

    @property
    def covered(self) -> Optional[bool]:
        if self.interval is None or self.value is None or len(self.interval) != 2:
            return None
        lo, hi = self.interval
        return lo is not None and hi is not None and lo <= self.value <= hi


# ---------------------------------------------------------------------------- bookkeeping (pure)
def dem_signal(run_dir: Path, base_dir: Path) -> Optional[float]:
    """RMS change of the DEM tables of ``run_dir`` against ``base_dir`` in error floors.

    Speeds in units of :func:`chutecli.analysis.uncertainty.speed_floor`, envelope limits
    in :data:`~chutecli.analysis.uncertainty.ENVELOPE_FLOOR_M`, on the bins both runs have.
    """
    import numpy as np
    import pandas as pd

    from chutecli.analysis import uncertainty as unc

    try:
        a = pd.read_csv(run_dir / "dem_velocity.csv")
        b = pd.read_csv(base_dir / "dem_velocity.csv")
        ea = pd.read_csv(run_dir / "dem_trajectory.csv")
        eb = pd.read_csv(base_dir / "dem_trajectory.csv")
    except (OSError, pd.errors.EmptyDataError):
        return None
    m = a.merge(b, on=["zone", "theta_deg"], suffixes=("", "_base"))
    z = list(((m.v_avg_mps - m.v_avg_mps_base) / unc.speed_floor(m.v_avg_mps_base)).dropna())
    ea["x_m"], eb["x_m"] = ea.x_m.round(4), eb.x_m.round(4)
    e = ea.merge(eb, on="x_m", suffixes=("", "_base"))
    for col in ("z_lower_m", "z_upper_m"):
        z += list(((e[col] - e[col + "_base"]) / unc.ENVELOPE_FLOOR_M).dropna())
    return float(np.sqrt(np.mean(np.square(z)))) if z else None


def ambiguous_group(truth: str, indistinguishable: Sequence[Sequence[str]]) -> Optional[list[str]]:
    """The group an ``ambiguous`` verdict is scored against: the one holding the truth, else the first."""
    groups = [list(g) for g in indistinguishable or [] if g]
    for g in groups:
        if truth in g:
            return g
    return groups[0] if groups else None


def record_from_diagnosis(job: Job, diagnosis: Optional[dict], dem_reused: bool = False) -> Record:
    """Score one diagnosis.json against the job's truth (``diagnosis`` None: the run failed)."""
    base = dict(case=job.case, truth=job.truth, value=job.value, seed=job.seed, dem_reused=dem_reused,
                synth_wall_s=job.synth_wall_s, dem_wall_s=job.dem_wall_s, diagnose_wall_s=job.diagnose_wall_s,
                deck=job.deck, strength_scale=job.strength_scale)
    if diagnosis is None:
        return Record(verdict="failed", error=job.error, **base)
    verdict = str(diagnosis.get("verdict"))
    group = ambiguous_group(job.truth, diagnosis.get("indistinguishable") or []) if verdict == "ambiguous" else None
    resolve = diagnosis.get("resolve") or None
    screening = {}
    if resolve and resolve.get("candidates"):
        sv = str(resolve.get("screening_verdict"))
        screening = dict(screening_verdict=sv, screening_group=ambiguous_group(
            job.truth, resolve.get("screening_indistinguishable") or []) if sv == "ambiguous" else None)
        # the recovered value and interval are the DEM stage's where it fitted the truth
        found = next((c for c in resolve["candidates"] if c.get("effect") == job.truth), None)
    else:
        found = None
    if found is None:
        found = next((c for c in diagnosis.get("candidates") or [] if c.get("effect") == job.truth), None)
    interval = found.get("interval") if found else None
    return Record(verdict=verdict, group=group, **screening,
                  recovered=None if found is None else found.get("value"),
                  interval=None if interval is None else list(interval),
                  delta_bic=None if found is None else found.get("delta_bic"), **base)


def confusion(records: Iterable[Record], effects: Sequence[str]) -> list[dict]:
    """True effect x verdict counts, one row per truth (effects in order, then ``none``).

    Columns: ``truth``, one per effect name, ``none``, ``ambiguous`` (all ambiguous
    verdicts), ``ambiguous (truth in group)`` (the subset whose group holds the truth),
    ``failed`` and ``runs``.  A verdict that is not a known effect, ``none``, ``ambiguous``
    or ``failed`` counts as ``failed``.
    """
    records = list(records)
    columns = [*effects, *VERDICTS_EXTRA]
    truths = [e for e in effects if any(r.truth == e for r in records)]
    truths += sorted({r.truth for r in records} - set(truths) - {"none"})
    if any(r.truth == "none" for r in records):
        truths.append("none")
    rows = []
    for t in truths:
        row = {"truth": t, **{c: 0 for c in columns}, "runs": 0}
        for r in records:
            if r.truth != t:
                continue
            row["runs"] += 1
            v = r.verdict if r.verdict in columns else "failed"
            row[v] += 1
            if r.truth_in_group:
                row["ambiguous (truth in group)"] += 1
        rows.append(row)
    return rows


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[Optional[float], Optional[float]]:
    """Wilson score interval of a proportion k/n (95 % for z = 1.96); (None, None) for n = 0."""
    if n == 0:
        return None, None
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def false_alarms(records: Iterable[Record]) -> dict:
    """Nulls whose verdict is not ``none`` (``ambiguous`` is an alarm too); failed runs left out."""
    nulls = [r for r in records if r.truth == "none" and r.verdict != "failed"]
    k = sum(r.verdict != "none" for r in nulls)
    lo, hi = wilson_interval(k, len(nulls))
    return {"nulls": len(nulls), "false_alarms": k, "rate": k / len(nulls) if nulls else None,
            "wilson95": [lo, hi], "verdicts": sorted({r.verdict for r in nulls})}


def scores(records: Iterable[Record]) -> dict[str, dict]:
    """Per true effect: named exactly, ambiguous with the truth in the group, missed (none), wrong, failed."""
    out: dict[str, dict] = {}
    for r in records:
        if r.truth == "none":
            continue
        s = out.setdefault(r.truth, {"runs": 0, "named": 0, "ambiguous_with_truth": 0, "missed": 0, "wrong": 0,
                                     "failed": 0, "concealed": [], "recovered": [], "covered": 0, "with_interval": 0,
                                     "signal": []})
        if r.signal_floors is not None:
            s["signal"].append(r.signal_floors)
        s["runs"] += 1
        if r.verdict == "failed":
            s["failed"] += 1
        elif r.verdict == r.truth:
            s["named"] += 1
        elif r.truth_in_group:
            s["ambiguous_with_truth"] += 1
        elif r.verdict == "none":
            s["missed"] += 1
        else:
            s["wrong"] += 1
        if r.value is not None:
            s["concealed"].append(r.value)
        if r.recovered is not None:
            s["recovered"].append(r.recovered)
        if r.covered is not None:
            s["with_interval"] += 1
            s["covered"] += bool(r.covered)
    return out


def screening_view(records: Iterable[Record]) -> list[Record]:
    """The same runs scored on the screening's verdicts (runs without a DEM stage as they are)."""
    from dataclasses import replace

    return [replace(r, verdict=r.screening_verdict, group=r.screening_group) if r.screening_verdict else r
            for r in records]


def power_curve(records: Iterable[Record]) -> dict[str, list[dict]]:
    """Per effect and strength scale: runs, named exactly (share, Wilson 95 %), median DEM signal."""
    out: dict[str, list[dict]] = {}
    groups: dict[tuple[str, float], list[Record]] = {}
    for r in records:
        if r.truth != "none" and r.verdict != "failed":
            groups.setdefault((r.truth, r.strength_scale), []).append(r)
    for (effect, scale), recs in sorted(groups.items()):
        k = sum(r.verdict == r.truth for r in recs)
        lo, hi = wilson_interval(k, len(recs))
        sig = [r.signal_floors for r in recs if r.signal_floors is not None]
        out.setdefault(effect, []).append({
            "strength_scale": scale, "values": sorted({r.value for r in recs if r.value is not None}),
            "runs": len(recs), "named": k, "share": k / len(recs), "wilson95": [lo, hi],
            "named_or_truth_in_group": sum(r.verdict == r.truth or r.truth_in_group for r in recs),
            "signal_floors_median": statistics.median(sig) if sig else None})
    return out


def strength_80(curve: list[dict]) -> Optional[dict]:
    """The lowest strength named in at least 80 % of its runs (None: not reached)."""
    for row in sorted(curve, key=lambda r: r["strength_scale"]):
        if row["share"] >= 0.8:
            return row
    return None


def _fmt(x, spec: str = ".3g") -> str:
    return "-" if x is None else format(x, spec)


def markdown(records: Sequence[Record], effects: Sequence[str], timing: dict) -> str:
    """The proof's tables for the README."""
    cols = [*effects, *VERDICTS_EXTRA]
    lines = ["Verdicts of `chute diagnose` on synthetic recordings (rows: the concealed effect; "
             "`ambiguous (truth in group)` is the part of `ambiguous` whose group holds the truth):", "",
             "| concealed | " + " | ".join(cols) + " | runs |", "|---|" + "---|" * (len(cols) + 1)]
    for row in confusion(records, effects):
        lines.append(f"| {row['truth']} | " + " | ".join(str(row[c]) for c in cols) + f" | {row['runs']} |")
    fa = false_alarms(records)
    lo, hi = fa["wilson95"]
    lines += ["", f"False alarms on nulls: {fa['false_alarms']} of {fa['nulls']}"
              + (f" ({100 * fa['rate']:.0f} %, Wilson 95 % interval {100 * lo:.0f}-{100 * hi:.0f} %)"
                 if fa["nulls"] else ""), "",
              "| effect | concealed | DEM signal (RMS change of the DEM tables, in error floors) | "
              "recovered (median; min-max) | interval covers the concealed value | named | "
              "ambiguous, truth in group | missed | wrong | failed |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name, s in scores(records).items():
        rec = s["recovered"]
        rec_text = f"{statistics.median(rec):.3g}; {min(rec):.3g}-{max(rec):.3g}" if rec else "-"
        conc = sorted(set(round(v, 6) for v in s["concealed"]))
        sig = f"{statistics.median(s['signal']):.2g}" if s["signal"] else "-"
        lines.append(f"| {name} | {', '.join(f'{v:g}' for v in conc) or '-'} | {sig} | {rec_text} | "
                     f"{s['covered']}/{s['with_interval']} | {s['named']}/{s['runs']} | {s['ambiguous_with_truth']} | "
                     f"{s['missed']} | {s['wrong']} | {s['failed']} |")
    curve = power_curve(records)
    if curve:
        lines += ["", "Power curve (named exactly; Wilson 95 %) and the 80 % strength:", "",
                  "| effect | strength scale | value(s) | DEM signal [floors] | named | share (95 %) | "
                  "named or truth in group |", "|---|---|---|---|---|---|---|"]
        for name, rows in curve.items():
            for row in rows:
                lo, hi = row["wilson95"]
                lines.append(f"| {name} | {row['strength_scale']:g} | {', '.join(f'{v:.4g}' for v in row['values'])} | "
                             f"{_fmt(row['signal_floors_median'], '.2g')} | {row['named']}/{row['runs']} | "
                             f"{100 * row['share']:.0f} % ({100 * lo:.0f}-{100 * hi:.0f} %) | "
                             f"{row['named_or_truth_in_group']}/{row['runs']} |")
            s80 = strength_80(rows)
            lines.append(f"| {name} | 80 % strength: {'not reached' if s80 is None else format(s80['strength_scale'], 'g')} "
                         "| | | | | |")
    lines += ["", "Wall times: " + ", ".join(f"{k} {_fmt(v, '.0f')} s" for k, v in timing.items())]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- running
def _call(cmd: list[str], log: Path) -> tuple[int, float, str]:
    """Run a command (cwd: the repository), its output to ``log``; exit code, wall time, last line."""
    t0 = time.monotonic()
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as fh:
        code = subprocess.call(cmd, cwd=ROOT, stdout=fh, stderr=subprocess.STDOUT)
    lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    return code, time.monotonic() - t0, lines[-1] if lines else ""


def baseline(case: Path, out: Path, fresh: bool) -> dict:
    """The case as written, run and analysed once (reused when complete and not --fresh)."""
    base = out / "base"
    if fresh and base.exists():
        shutil.rmtree(base)
    if not (base / "summary.json").is_file():
        code, wall, last = _call(CHUTE + ["dem", "run", str(case), "--out", str(base), "--no-analyse", "--overwrite"],
                                 out / "base.log")
        if code != 0:
            raise SystemExit(f"baseline DEM run of {case} failed: {last} (log {out / 'base.log'})")
        code, _, last = _call(CHUTE + ["dem", "analyse", str(base)], out / "base_analyse.log")
        if code != 0:
            raise SystemExit(f"analysis of the baseline {base} failed: {last}")
    manifest = json.loads((base / "run.json").read_text())
    summary = json.loads((base / "summary.json").read_text())
    envelope_rows = len((base / "dem_trajectory.csv").read_text().splitlines()) - 1
    zones = (["trajectory"] if envelope_rows > 0 else []) + [z for z in ("hood", "spoon") if z in summary["zones"]]
    return {"directory": str(base), "wall_time_s": manifest.get("wall_time_s"), "zones": zones,
            "steady_window_s": summary["steady_window_s"]}


def synth(job: Job, fresh: bool) -> Job:
    if (job.out / "truth.json").is_file() and not fresh:
        truth = json.loads((job.out / "truth.json").read_text())
        same = (truth["effect"] == job.truth and truth["seed"] == job.seed
                and (job.value is None or math.isclose(truth["value"], job.value, rel_tol=1e-9)))
        if same:  # made by an earlier run of the proof: reuse it
            job.dem_wall_s = truth["dem"].get("wall_time_s")
            job.synth_wall_s = truth["dem"].get("synth_time_s")
            return job
    cmd = CHUTE + ["synth", job.truth_case or job.case, "--out", str(job.out), "--seed", str(job.seed), "--overwrite"]
    if job.truth != "none" and job.dem_from is None:
        cmd += ["--effect", f"{job.truth}={job.value!r}"]
    if job.dem_from is not None:
        cmd += ["--dem-from", str(job.dem_from)]
    code, wall, last = _call(cmd, job.out.parent / f"{job.out.name}.synth.log")
    job.synth_wall_s = wall
    if code != 0:
        job.error = f"chute synth: {last}"
    else:
        job.dem_wall_s = json.loads((job.out / "truth.json").read_text())["dem"].get("wall_time_s")
    return job


#: Extra options of every ``chute diagnose`` of the proof (``--resolve ...`` from the command line).
DIAGNOSE_OPTIONS: list[str] = []


#: Score a recording from the diagnosis.json an earlier run of the proof left in its folder
#: instead of diagnosing it again (``--reuse-diagnoses``: a --resolve diagnosis re-runs DEM).
REUSE_DIAGNOSES: list[bool] = [False]


def diagnose(job: Job, base: Path, timeout_s: float) -> tuple[Job, Optional[dict]]:
    if job.error:
        return job, None
    out = job.out / "diagnosis"
    if REUSE_DIAGNOSES[0] and (out / "diagnosis.json").is_file():
        return job, json.loads((out / "diagnosis.json").read_text())
    shutil.rmtree(out, ignore_errors=True)
    cmd = CHUTE + ["diagnose", str(job.out / "case.yaml"), "--dem", str(base), "--out", str(out), *DIAGNOSE_OPTIONS]
    log = job.out.parent / f"{job.out.name}.diagnose.log"
    t0 = time.monotonic()
    try:
        with open(log, "w") as fh:
            code = subprocess.call(cmd, cwd=ROOT, stdout=fh, stderr=subprocess.STDOUT, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        job.error = f"chute diagnose ran past {timeout_s:g} s"
        return job, None
    job.diagnose_wall_s = time.monotonic() - t0
    if code != 0 or not (out / "diagnosis.json").is_file():
        lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
        job.error = f"chute diagnose exited {code}: {lines[-1] if lines else ''}"
        return job, None
    return job, json.loads((out / "diagnosis.json").read_text())


def diagnose_joint(jobs: Sequence[Job], bases: Sequence[Path], out: Path, timeout_s: float) -> tuple[Job, Optional[dict]]:
    """One diagnosis over the same concealed effect and seed at every operating point at once."""
    first = jobs[0]
    joint = Job("joint", first.truth, first.value, first.seed, out)
    failed = [j for j in jobs if j.error]
    if failed:
        joint.error = failed[0].error
        return joint, None
    shutil.rmtree(out, ignore_errors=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = CHUTE + ["diagnose", *[str(j.out / "case.yaml") for j in jobs]]
    for b in bases:
        cmd += ["--dem", str(b)]
    cmd += ["--out", str(out), *DIAGNOSE_OPTIONS]
    log = out.parent / f"{out.name}.diagnose.log"
    t0 = time.monotonic()
    try:
        with open(log, "w") as fh:
            code = subprocess.call(cmd, cwd=ROOT, stdout=fh, stderr=subprocess.STDOUT, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        joint.error = f"chute diagnose ran past {timeout_s:g} s"
        return joint, None
    joint.diagnose_wall_s = time.monotonic() - t0
    if code != 0 or not (out / "diagnosis.json").is_file():
        lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
        joint.error = f"chute diagnose exited {code}: {lines[-1] if lines else ''}"
        return joint, None
    return joint, json.loads((out / "diagnosis.json").read_text())


def truth_cases(case_path: Path, case, out: Path, decks: Sequence[str]) -> dict[str, Optional[str]]:
    """Write the perturbed decks' case files (the case's name kept: synth hands on this case)."""
    from chutecli.spec.overrides import with_overrides, write_case

    paths: dict[str, Optional[str]] = {}
    for deck in decks:
        over = TRUTH_DECKS[deck](case)
        if not over:
            paths[deck] = None
            continue
        path = out / f"truth_deck_{deck}.yaml"
        perturbed = with_overrides(case, over)
        if case.recordings:
            raise SystemExit(f"{case_path}: a proof case has no recordings (synth writes them)")
        write_case(perturbed, path, header=f"{case_path} with the truth deck '{deck}': {over} (benchmarks/diagnose_proof.py)")
        paths[deck] = str(path)
    return paths


def scaled_value(effect, case, strength: float, scale: float) -> float:
    """The effect's value moved from its null by ``scale`` of the way to ``strength``."""
    x0 = float(effect.null(case))
    return x0 + scale * (strength - x0)


def plan(case_path: Path, case, out: Path, effects: Sequence[str], strengths: dict, seeds: int, nulls: int,
         null_dem_runs: Optional[int], scales: Sequence[float] = (1.0,), decks: Sequence[str] = ("own",),
         first_null: int = 1, first_seed: int = 1) -> list[Job]:
    """The synthetic recordings of one case: effects x strengths x seeds ``first_seed..seeds``, then
    the nulls ``first_null..nulls``; the truth decks cycle over the seeds (seed k uses deck
    (k - 1) mod len(decks), null i deck (i - 1) mod len(decks))."""
    from chutecli.analysis.effects import EFFECTS

    cases = truth_cases(case_path, case, out, decks)
    jobs = []
    for name in effects:
        for scale in scales:
            value = scaled_value(EFFECTS[name], case, float(strengths[name](case)), scale)
            tag = "" if scale == 1.0 else f"_x{scale:g}"  # a folder's name does not depend on the other scales run
            for k in range(first_seed, seeds + 1):
                deck = decks[(k - 1) % len(decks)]
                jobs.append(Job(str(case_path), name, value, k, out / f"{name}{tag}_s{k}", truth_case=cases[deck],
                                deck=deck, strength_scale=scale))
    m = nulls if null_dem_runs is None else max(1, min(null_dem_runs, nulls))
    for i in range(first_null, nulls + 1):
        dem_from = None if i <= m else out / f"null_s{NULL_SEED_BASE + (i - 1) % m + 1}" / "dem"
        deck = decks[(i - 1) % len(decks)] if dem_from is None else decks[((i - 1) % m) % len(decks)]
        jobs.append(Job(str(case_path), "none", None, NULL_SEED_BASE + i, out / f"null_s{NULL_SEED_BASE + i}", dem_from,
                        truth_case=cases[deck], deck=deck))
    return jobs


def _parse_strengths(items: Sequence[str]) -> dict[str, float]:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--strength: expected NAME=VALUE, got {item!r}")
        out[name.strip()] = float(value)
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    from chutecli.analysis.effects import EFFECTS
    from chutecli.spec.loader import load_case

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", nargs="+", default=[c for c in DEFAULT_CASES if (ROOT / c).is_file()])
    ap.add_argument("--effects", nargs="+", default=list(EFFECTS), choices=list(EFFECTS), metavar="NAME")
    ap.add_argument("--seeds", type=int, default=3, help="seeds per effect")
    ap.add_argument("--nulls", type=int, default=5, help="null recordings (no effect, new seed) per case")
    ap.add_argument("--null-dem-runs", type=int, default=None,
                    help="DEM runs behind the nulls (default: one per null); the rest resample them")
    ap.add_argument("--strength", action="append", default=[], metavar="NAME=VALUE",
                    help="override an effect's strength (repeatable)")
    ap.add_argument("--jobs", type=int, default=1, help="runs at once (each LIGGGHTS run uses one process)")
    ap.add_argument("--diagnose-timeout", type=float, default=3600.0, help="seconds per chute diagnose")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--fresh", action="store_true", help="rerun DEM runs already complete in --out")
    ap.add_argument("--strength-scales", nargs="+", type=float, default=[1.0],
                    help="strengths as shares of the way from each effect's null to STRENGTHS (e.g. 0.5 1.0)")
    ap.add_argument("--truth-decks", nargs="+", default=["own"], choices=list(TRUTH_DECKS),
                    help="decks the truth is made with, cycled over the seeds (the baseline is always 'own')")
    ap.add_argument("--synth-only", action="store_true",
                    help="make the synthetic recordings' DEM runs and stop (a later run with the same plan reuses them)")
    ap.add_argument("--only-made", action="store_true",
                    help="diagnose only the planned recordings an earlier run already made; make no new DEM run "
                         "(a proof cut short by its time budget, scored on what exists)")
    ap.add_argument("--first-null", type=int, default=1,
                    help="number of the first null made (nulls first..--nulls: more nulls on top of an earlier run's)")
    ap.add_argument("--first-seed", type=int, default=1,
                    help="first effect seed (seeds first..--seeds: more seeds on top of an earlier run's)")
    ap.add_argument("--reuse-diagnoses", action="store_true",
                    help="score a recording from the diagnosis.json an earlier run left in its folder instead of "
                         "diagnosing it again (a --resolve diagnosis runs DEM)")
    ap.add_argument("--merge-runs", type=Path, nargs="+", default=[], metavar="RUNS_CSV",
                    help="score these earlier proofs' runs.csv rows together with this run's (their DEM folders may be gone)")
    ap.add_argument("--resolve", action="store_true", help="diagnose with the DEM stage (chute diagnose --resolve)")
    ap.add_argument("--resolve-top", type=int, default=3)
    ap.add_argument("--resolve-points", type=int, default=2, help="DEM values per candidate besides the baseline")
    ap.add_argument("--joint", action="store_true",
                    help="also diagnose every effect and seed over all --cases at once (their operating points "
                         "together, as a rig recorded at several feed rates); scored as case 'joint'")
    args = ap.parse_args(argv)
    given = _parse_strengths(args.strength)
    unknown = set(given) - set(EFFECTS)
    if unknown:
        raise SystemExit(f"--strength: unknown effect(s) {', '.join(sorted(unknown))}")
    strengths = {**STRENGTHS, **{k: (lambda case, v=v: v) for k, v in given.items()}}
    REUSE_DIAGNOSES[0] = args.reuse_diagnoses
    if args.resolve:
        DIAGNOSE_OPTIONS[:] = ["--resolve", "--resolve-top", str(args.resolve_top),
                               "--resolve-points", str(args.resolve_points), "--overwrite"]

    t_start = time.monotonic()
    records: list[Record] = []
    bases = {}
    all_jobs: dict[str, list[Job]] = {}
    for case_text in args.cases:
        case_path = Path(case_text)
        case = load_case(ROOT / case_path if not case_path.is_absolute() else case_path)
        out = args.out / case_path.stem
        out.mkdir(parents=True, exist_ok=True)
        print(f"[{case_path.stem}] baseline DEM run ...", flush=True)
        bases[case_path.stem] = base = baseline(case_path, out, args.fresh)
        base["strengths"] = {name: float(strengths[name](case)) for name in args.effects}
        print(f"[{case_path.stem}] baseline: {base['wall_time_s']:.1f} s, zones {', '.join(base['zones'])}", flush=True)
        jobs = plan(case_path, case, out, args.effects, strengths, args.seeds, args.nulls, args.null_dem_runs,
                    args.strength_scales, args.truth_decks, args.first_null, args.first_seed)
        if args.only_made:
            made = [j for j in jobs if (j.out / "truth.json").is_file() and (j.out / "case.yaml").is_file()]
            print(f"[{case_path.stem}] --only-made: {len(made)} of {len(jobs)} planned recordings exist", flush=True)
            jobs = made
        all_jobs[case_path.stem] = jobs
        running = [j for j in jobs if j.dem_from is None]
        resampled = [j for j in jobs if j.dem_from is not None]
        with ThreadPoolExecutor(max(1, args.jobs)) as pool:
            for j in pool.map(lambda j: synth(j, args.fresh), running):
                print(f"[{case_path.stem}] synth {j.out.name}: {j.error or f'{j.synth_wall_s:.0f} s'}", flush=True)
        for j in resampled:
            synth(j, args.fresh)
        if args.synth_only:
            continue
        with ThreadPoolExecutor(max(1, args.jobs)) as pool:
            for j, diagnosis in pool.map(lambda j: diagnose(j, Path(base["directory"]), args.diagnose_timeout), jobs):
                r = record_from_diagnosis(j, diagnosis, dem_reused=j.dem_from is not None)
                r.signal_floors = dem_signal(j.out / "dem", Path(base["directory"]))
                records.append(r)
                print(f"[{case_path.stem}] {j.out.name}: verdict {r.verdict}"
                      + (f" ({r.error})" if r.error else ""), flush=True)

    if args.synth_only:
        print(f"synthetic recordings made in {args.out} ({time.monotonic() - t_start:.0f} s); no diagnosis (--synth-only)")
        return 0
    if args.joint and len(all_jobs) > 1:
        names = list(all_jobs)
        by_key = [{(j.truth, j.seed): j for j in all_jobs[n]} for n in names]
        keys = [k for k in by_key[0] if all(k in b for b in by_key[1:])]
        base_dirs = [Path(bases[n]["directory"]) for n in names]

        def one(key):
            jobs = [b[key] for b in by_key]
            return diagnose_joint(jobs, base_dirs, args.out / "joint" / f"{key[0]}_s{key[1]}", args.diagnose_timeout)

        with ThreadPoolExecutor(max(1, args.jobs)) as pool:
            for j, diagnosis in pool.map(one, keys):
                r = record_from_diagnosis(j, diagnosis)
                records.append(r)
                print(f"[joint] {j.out.name}: verdict {r.verdict}" + (f" ({r.error})" if r.error else ""), flush=True)

    for path in args.merge_runs:
        earlier = records_from_csv(path)
        print(f"--merge-runs: {len(earlier)} scored runs from {path}", flush=True)
        records = earlier + records
    args.out.mkdir(parents=True, exist_ok=True)
    _write_csv(args.out / "runs.csv", [_run_row(r) for r in records])
    _write_csv(args.out / "confusion.csv", confusion(records, args.effects))
    synth_times = [r.synth_wall_s for r in records if r.synth_wall_s is not None and not r.dem_reused]
    diag_times = [r.diagnose_wall_s for r in records if r.diagnose_wall_s is not None and r.verdict != "failed"]
    timing = {
        "baseline DEM run (median over cases)": statistics.median([b["wall_time_s"] for b in bases.values()]) if bases else None,
        "chute synth with its DEM run (median)": statistics.median(synth_times) if synth_times else None,
        "chute diagnose (median)": statistics.median(diag_times) if diag_times else None,
        "whole proof": time.monotonic() - t_start,
    }
    screened = screening_view(records)
    summary = {"cases": bases, "effects": args.effects, "seeds": args.seeds, "nulls": args.nulls, "null_dem_runs": args.null_dem_runs,
               "strength_scales": args.strength_scales, "truth_decks": args.truth_decks, "resolve": args.resolve,
               "false_alarms": false_alarms(records), "scores": scores(records), "timing_s": timing,
               "power_curve": power_curve(records),
               "screening": {"false_alarms": false_alarms(screened), "confusion": confusion(screened, args.effects),
                             "power_curve": power_curve(screened)} if args.resolve else None,
               "command": " ".join(["python", "benchmarks/diagnose_proof.py", *(argv if argv is not None else sys.argv[1:])])}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    groups: dict[str, list[Record]] = {}
    for r in records:
        groups.setdefault(Path(r.case).stem if r.case != "joint" else "joint (all cases diagnosed together)", []).append(r)
    if len(groups) == 1:
        text = markdown(records, args.effects, timing)
    else:
        text = "\n".join(f"#### {name}\n\n" + markdown(recs, args.effects, timing) for name, recs in groups.items())
        text += "\n#### All operating points pooled\n\n" + markdown(records, args.effects, timing)
    summary["by_case"] = {name: {"false_alarms": false_alarms(recs), "scores": scores(recs)} for name, recs in groups.items()}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if args.resolve:
        text += "\n#### Screening alone (the same diagnoses' screening verdicts)\n\n" + markdown(screened, args.effects, timing)
        _write_csv(args.out / "confusion_screening.csv", confusion(screened, args.effects))
    (args.out / "proof.md").write_text(text)
    print(text)
    return 0


def records_from_csv(path: Path) -> list[Record]:
    """The scored runs of an earlier proof's ``runs.csv`` (``--merge-runs``), as :func:`_run_row` wrote them."""
    import csv
    from dataclasses import fields

    def num(x: str) -> Optional[float]:
        return None if x in ("", "None") else float(x)

    kinds = {f.name: f.type for f in fields(Record)}
    out = []
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            kw: dict = {}
            for name, text in row.items():
                if name not in kinds or name in ("truth_in_group", "covered"):
                    continue
                kind = str(kinds[name])
                if name in ("group", "screening_group"):
                    kw[name] = text.split("|") if text and not text.startswith("[") else (
                        json.loads(text.replace("'", '"')) if text else None)
                elif name == "interval":
                    kw[name] = [float(v) for v in text.split("..")] if text else None
                elif name == "dem_reused":
                    kw[name] = text == "True"
                elif name == "seed":
                    kw[name] = int(float(text)) if text else None
                elif "float" in kind:
                    kw[name] = num(text)
                else:
                    kw[name] = text if text != "" else None
            kw.setdefault("strength_scale", 1.0)
            kw["strength_scale"] = kw["strength_scale"] if kw["strength_scale"] is not None else 1.0
            kw["deck"] = kw.get("deck") or "own"
            out.append(Record(**kw))
    return out


def _run_row(r: Record) -> dict:
    d = asdict(r)
    d["group"] = "|".join(r.group) if r.group else ""
    d["interval"] = "" if r.interval is None else f"{r.interval[0]}..{r.interval[1]}"
    d["truth_in_group"] = r.truth_in_group
    d["covered"] = r.covered
    return d


def _write_csv(path: Path, rows: list[dict]) -> None:
    import csv

    fields: list[str] = []
    for row in rows:
        fields += [k for k in row if k not in fields]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    raise SystemExit(main())
