"""Parameter sweeps of a case: a Cartesian product or a listed design of runs.

A sweep is planned, run, then collected - three steps with one folder layout, so a
sweep run on this machine and one spread over a cluster end in the same tables::

    OUT/sweep_plan.json        the engine, the varied keys, one entry per run
    OUT/cases/<run>.yaml       each run's case, self-contained (recordings copied beside it)
    OUT/cases/recordings/      the recordings the cases name
    OUT/runs/<run>/            each run's own outputs (chute flow or chute dem run)
    OUT/jobs.txt               (--emit-jobs) one shell command per run, relative to OUT
    OUT/slurm_array.sh         (--emit-jobs) a SLURM array job running one line per task
    OUT/sweep.csv              one row per run: varied values, status, entry and exit per zone
    OUT/sweep_velocity.csv     speed against θ per zone, every run
    OUT/<output>.png           one plot per output; velocity_<zone>.png all runs' profiles

Each run is exactly the command its line in ``jobs.txt`` holds (``chute flow`` for the
analytic engine, ``chute dem run`` for DEM); locally they run in parallel
(``--jobs``: processes for the analytic model, which holds the interpreter, threads
round the LIGGGHTS subprocesses for DEM).  Elsewhere, any scheduler that runs one
line per task works (SLURM's array jobs: ``slurm_array.sh``; GNU parallel;
``xargs -P``); ``chute sweep --collect OUT`` then gathers the tables.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import re
import shlex
import shutil
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np
import pandas as pd

from chutecli import __version__
from chutecli.errors import CaseError, ChuteError
from chutecli.io import folder_mode, write_json, write_text
from chutecli.spec.loader import data_lines, read_text, read_yaml
from chutecli.spec.model import Case
from chutecli.spec.overrides import parse_value, with_overrides, write_case

ENGINES = ("roberts", "dem")
PLAN = "sweep_plan.json"
JOBS = "jobs.txt"
SLURM = "slurm_array.sh"
ZONES = ("hood", "spoon")
_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")


# --------------------------------------------------------------------------- designs
def cartesian(assignments: dict[str, list]) -> list[dict[str, Any]]:
    """Every combination of the values of each key (the first key varies slowest)."""
    if not assignments:
        raise ValueError("nothing to vary")
    keys = list(assignments)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(assignments[k] for k in keys))]


def _csv_design(path: Path) -> list[dict[str, Any]]:
    source = str(path)
    lines = data_lines(read_text(path))
    if len(lines) < 2:
        raise CaseError(source, "", "expected a header of key paths and at least one run")
    header = [c.strip() for c in next(csv.reader(io.StringIO(lines[0][1])))]
    if any(not h for h in header) or len(set(header)) != len(header):
        raise CaseError(source, f"line {lines[0][0]}", "expected distinct, non-empty column names (key paths)")
    runs = []
    for no, line in lines[1:]:
        cells = [c.strip() for c in next(csv.reader(io.StringIO(line)))]
        if len(cells) != len(header):
            raise CaseError(source, f"line {no}", f"expected {len(header)} cells, got {len(cells)}")
        run = {h: parse_value(c) for h, c in zip(header, cells) if c != ""}
        run["_line"] = f"{source}, line {no}"  # a run's bad key is the design file's line, not the case's
        runs.append(run)
    return runs


def _yaml_design(path: Path) -> list[dict[str, Any]]:
    source = str(path)
    data = read_yaml(path)
    if not isinstance(data, dict) or (("runs" in data) == ("vary" in data)):
        raise CaseError(source, "", "expected either 'runs:' (a list of {key path: value}) or 'vary:' ({key path: [values]})")
    if "vary" in data:
        vary = data["vary"]
        if not isinstance(vary, dict) or not vary:
            raise CaseError(source, "vary", "expected a mapping of key paths to lists of values")
        for k, v in vary.items():
            if not isinstance(v, list) or not v:
                raise CaseError(source, f"vary.{k}", "expected a non-empty list of values")
        return cartesian({str(k): v for k, v in vary.items()})
    runs = data["runs"]
    if not isinstance(runs, list) or not runs:
        raise CaseError(source, "runs", "expected a non-empty list of runs")
    out = []
    for i, r in enumerate(runs):
        if not isinstance(r, dict):
            raise CaseError(source, f"runs[{i}]", "expected a mapping of key paths to values")
        out.append({**{str(k): v for k, v in r.items()}, "_line": f"{source}: runs[{i}]"})
    return out


def design_from_file(path: Path, case: Case) -> list[dict[str, Any]]:
    """The runs of a listed design: CSV (a ``run`` column names them) or YAML."""
    path = Path(path)
    if path.suffix.lower() in (".yaml", ".yml"):
        return _yaml_design(path)
    if path.suffix.lower() == ".csv":
        return _csv_design(path)
    raise CaseError(str(path), "", "expected a .csv or .yaml design file")


# --------------------------------------------------------------------------- plan
@dataclass(frozen=True)
class SweepRun:
    id: str
    overrides: dict[str, Any]
    case: Case


@dataclass
class SweepPlan:
    base: Case
    engine: str
    keys: list[str]
    runs: list[SweepRun]
    n_procs: int = 1


def _run_ids(runs: list[dict[str, Any]]) -> list[str]:
    ids = []
    for i, r in enumerate(runs, start=1):
        label = r.get("run")
        base = _SAFE.sub("_", str(label)).strip("_") if label not in (None, "") else f"run_{i:03d}"
        ids.append(base or f"run_{i:03d}")
    counts = {b: ids.count(b) for b in ids}
    seen: dict[str, int] = {}
    out = []
    for b in ids:
        seen[b] = seen.get(b, 0) + 1
        out.append(f"{b}_{seen[b]}" if counts[b] > 1 else b)
    return out


def plan_sweep(case: Case, runs: list[dict[str, Any]], *, engine: str = "roberts", n_procs: int = 1) -> SweepPlan:
    """Validate every run's case before anything runs (a bad key or value is a
    CaseError naming its key path, and the run it came from)."""
    if engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r}")
    if not runs:
        raise CaseError(case.source or "<case>", "", "the sweep has no runs")
    ids = _run_ids(runs)
    keys: list[str] = []
    for r in runs:
        keys.extend(k for k in r if k not in ("run", "_line") and k not in keys)
    planned = []
    for rid, r in zip(ids, runs):
        over = {k: v for k, v in r.items() if k not in ("run", "_line")}
        text = ", ".join(f"{k}={v}" for k, v in over.items())
        try:
            c = with_overrides(case, over, name_suffix=f"[{rid}: {text}]")
            if engine == "dem":
                from chutecli.dem.deck import render_deck

                render_deck(c, n_procs=n_procs)
            else:
                from chutecli.predict.transfer import check_reachable

                check_reachable(c)
        except CaseError as exc:
            where = f" ({r['_line']})" if "_line" in r else ""
            raise CaseError(exc.file, exc.key, f"{exc.message}{where}") from None
        planned.append(SweepRun(rid, over, c))
    return SweepPlan(case, engine, keys, planned, n_procs)


# --------------------------------------------------------------------------- folder
def _prepare(out: Path, overwrite: bool) -> None:
    from chutecli.io import check_output_folder

    check_output_folder(out, overwrite=overwrite)  # the one rule: empty, a file, unwritable, holding results
    if out.exists() and any(out.iterdir()):
        for sub in ("cases", "runs"):
            shutil.rmtree(out / sub, ignore_errors=True)
        for f in out.glob("*"):
            if f.is_file() and (f.suffix in (".csv", ".png", ".json", ".txt", ".sh")):
                f.unlink()
    out.mkdir(parents=True, exist_ok=True)


def _command(plan_engine: str, run_id: str, n_procs: int) -> list[str]:
    case = f"cases/{run_id}.yaml"
    if plan_engine == "dem":
        cmd = ["chute", "-q", "dem", "run", case, "--out", f"runs/{run_id}"]
        if n_procs > 1:
            cmd += ["--np", str(n_procs)]
        return cmd
    return ["chute", "-q", "flow", case, "--out", f"runs/{run_id}"]


def write_plan(plan: SweepPlan, out: Path) -> Path:
    """The run cases (self-contained, recordings copied) and sweep_plan.json."""
    cases_dir = out / "cases"
    (cases_dir / "recordings").mkdir(parents=True, exist_ok=True)
    base_dir = Path(plan.base.source).parent if plan.base.source else Path.cwd()
    recordings = []
    for rec in plan.base.recordings:
        src = (base_dir / rec.file).resolve()
        dest = cases_dir / "recordings" / src.name
        if src.is_file():
            shutil.copyfile(src, dest)
        recordings.append({**rec.model_dump(mode="json", exclude_none=True), "file": f"recordings/{src.name}"})
    entries = []
    for r in plan.runs:
        case = with_overrides(r.case, {"recordings": recordings}) if recordings else r.case
        write_case(case, cases_dir / f"{r.id}.yaml",
                   header=f"Run {r.id} of a chute sweep of {plan.base.source}: " +
                          ", ".join(f"{k} = {v}" for k, v in r.overrides.items()))
        entries.append({"id": r.id, "overrides": r.overrides, "case": f"cases/{r.id}.yaml",
                        "command": shlex.join(_command(plan.engine, r.id, plan.n_procs))})
    data = {"chute_version": __version__, "engine": plan.engine, "base_case": plan.base.source,
            "base_name": plan.base.name, "keys": plan.keys, "n_procs": plan.n_procs, "runs": entries}
    return write_json(out / PLAN, data, stamp=False)


def emit_jobs(plan: SweepPlan, out: Path, *, overwrite: bool = False) -> dict[str, Path]:
    """Write the plan, ``jobs.txt`` (one self-contained command per run, run from OUT)
    and ``slurm_array.sh`` (``sbatch slurm_array.sh`` from OUT); run nothing."""
    _prepare(out, overwrite)
    write_plan(plan, out)
    lines = [shlex.join(_command(plan.engine, r.id, plan.n_procs)) for r in plan.runs]
    jobs = write_text(out / JOBS, "\n".join(lines) + "\n")
    venv = Path(sys.executable).parent.parent
    n = len(lines)
    slurm = write_text(out / SLURM, f"""#!/bin/bash
# A SLURM array job of the chute sweep in this folder ({n} runs), written by chute sweep --emit-jobs.
# Submit from this folder:   sbatch slurm_array.sh
# then gather the results:   chute sweep --collect .
# Every task runs one line of {JOBS} (paths relative to this folder, which must be on a
# file system the nodes share); chute and LIGGGHTS must be installed on the nodes.
#SBATCH --job-name=chute-sweep
#SBATCH --array=1-{n}
#SBATCH --ntasks={plan.n_procs}
#SBATCH --cpus-per-task=1
#SBATCH --output=runs/slurm_%A_%a.log
set -euo pipefail
cd "${{SLURM_SUBMIT_DIR:-.}}"
CHUTE_VENV="${{CHUTE_VENV:-{venv}}}"
if [ -f "$CHUTE_VENV/bin/activate" ]; then source "$CHUTE_VENV/bin/activate"; fi
mkdir -p runs
line=$(sed -n "${{SLURM_ARRAY_TASK_ID}}p" {JOBS})
echo "task $SLURM_ARRAY_TASK_ID: $line"
bash -c "$line"
""")
    slurm.chmod(folder_mode())  # executable, as far as the umask lets a new program be
    return {"plan": out / PLAN, "commands": jobs, "slurm": slurm}


# --------------------------------------------------------------------------- running
def _run_roberts(case_path: str, out_dir: str) -> Optional[str]:
    """The analytic run of one case file: the tables ``chute flow`` writes (flow.csv,
    summary.json), without its plot, which a sweep draws once for all runs.  None or
    the error."""
    from chutecli.analysis.compare import exit_errors
    from chutecli.predict.transfer import predict_flow
    from chutecli.report.outputs import write_csv, write_json
    from chutecli.spec.loader import load_case
    from chutecli.spec.recordings import load_recordings

    try:
        case = load_case(case_path)
        recordings = load_recordings(case)
        result = predict_flow(case, recordings=recordings)
    except ChuteError as exc:
        return str(exc)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # the same tables as chutecli.report.outputs.write_flow_outputs
    extra: dict[str, list] = {}
    for rec in recordings:
        if hasattr(rec.data, "theta_deg"):
            extra.setdefault(rec.zone, []).extend(np.asarray(rec.data.theta_deg).tolist())
    summary = result.summary()
    summary["recordings"] = exit_errors(result, recordings)
    write_csv(out / "flow.csv", result.table(extra))
    write_json(out / "summary.json", summary)
    return None


def _run_dem(case_path: str, out_dir: str, profile, on_progress=None) -> Optional[str]:
    """The DEM run of one case file (what ``chute dem run`` does, analysis included)."""
    from chutecli.analysis.dem_reduce import reduce_run
    from chutecli.dem.run import run_dem
    from chutecli.report.outputs import write_dem_outputs
    from chutecli.spec.loader import load_case

    try:
        case = load_case(case_path)
        run_dem(case, Path(out_dir), profile, overwrite=True, on_progress=on_progress)
        write_dem_outputs(reduce_run(Path(out_dir)))
    except ChuteError as exc:
        return str(exc)
    return None


def run_sweep(plan: SweepPlan, out: Path, *, profile=None, jobs: int = 1, overwrite: bool = False,
              say: Callable[[str], None] = lambda s: None, shown: Optional[Path] = None) -> "SweepResult":
    """Run every planned run on this machine (``jobs`` at a time), then collect.

    ``shown`` is where ``out`` will be once the command swaps it in (``chute sweep`` writes
    beside its --out): messages and the runs' errors name that place.
    """
    where = (lambda text: text.replace(str(out), str(shown))) if shown is not None else (lambda text: text)
    if plan.engine == "dem" and profile is None:
        raise ValueError("a DEM sweep needs an engine profile")
    _prepare(out, overwrite)
    write_plan(plan, out)
    (out / "runs").mkdir(exist_ok=True)
    args = [(str(out / "cases" / f"{r.id}.yaml"), str(out / "runs" / r.id)) for r in plan.runs]
    errors: dict[str, Optional[str]] = {}
    if plan.engine == "roberts":
        if jobs > 1:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                results = list(pool.map(_run_roberts, *zip(*args)))
        else:
            results = [_run_roberts(*a) for a in args]
    else:
        from chutecli.calibrate.parallel import Cancel, run_parallel

        cancel = Cancel()

        def one(a):
            say(where(f"running DEM {Path(a[0]).stem} in {a[1]}"))
            error = _run_dem(a[0], a[1], profile, on_progress=cancel.check)
            if cancel.event.is_set():
                raise KeyboardInterrupt  # do not report an interrupted sweep as finished
            return error

        results = run_parallel(one, args, jobs, cancel, where(str(out / "runs")))
    for r, e in zip(plan.runs, results):
        e = where(e) if e else e
        errors[r.id] = e
        if e:
            say(f"{r.id} failed: {e}")
    return collect(out, errors=errors)


# --------------------------------------------------------------------------- collecting
@dataclass
class SweepResult:
    out: Path
    engine: str
    keys: list[str]
    rows: list[dict[str, Any]]
    profiles: pd.DataFrame
    files: list[Path] = field(default_factory=list)

    def table(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows)

    @property
    def outputs(self) -> list[str]:
        t = self.table()
        cols = [c for c in t.columns if c.endswith("_v_mps") or c.endswith("_along_belt_mps")]
        return [c for c in cols if pd.to_numeric(t[c], errors="coerce").notna().any()]

    def describe(self) -> list[str]:
        t = self.table()
        lines = [f"sweep of {len(t)} run(s) ({self.engine}) over {', '.join(self.keys)}"]
        show = [c for c in ("hood_exit_v_mps", "spoon_exit_v_mps") if c in t.columns]
        for _, row in t.iterrows():
            values = ", ".join(f"{k.split('.')[-1]} = {row[k]}" for k in self.keys)
            if row["status"] != "ok":
                lines.append(f"  {row['run']}: {values} -> {row['status']}: {row.get('error', '')}")
                continue
            outs = ", ".join(f"{c} {row[c]:.3f}" for c in show if pd.notna(row.get(c)))
            lines.append(f"  {row['run']}: {values} -> {outs}")
        return lines


def _row_from_summary(engine: str, summary: dict) -> dict[str, Any]:
    row: dict[str, Any] = {}
    zones = summary.get("zones", {})
    for zone in ZONES:
        z = zones.get(zone)
        if not z:
            continue
        if engine == "dem":
            row.update({f"{zone}_entry_theta_deg": z.get("entry_theta_deg"), f"{zone}_entry_v_mps": z.get("entry_v_avg_mps"),
                        f"{zone}_exit_theta_deg": z.get("exit_theta_deg"), f"{zone}_exit_v_mps": z.get("exit_v_avg_mps"),
                        f"{zone}_samples": z.get("samples")})
        else:
            row.update({f"{zone}_entry_theta_deg": z.get("entry_theta_deg"), f"{zone}_entry_v_mps": z.get("entry_speed_mps"),
                        f"{zone}_exit_theta_deg": z.get("exit_theta_deg"), f"{zone}_exit_v_mps": z.get("exit_speed_mps"),
                        f"{zone}_ended": z.get("ended")})
    if engine == "roberts":
        rc = zones.get("receiving_conveyor")
        if rc:
            row["landing_v_along_belt_mps"] = rc.get("landing_speed_along_belt_mps")
        for zone, loads in (summary.get("liner_loads") or {}).items():
            row[f"{zone}_impact_pressure_pa"] = loads.get("impact_pressure_pa")
            row[f"{zone}_peak_arc_pressure_pa"] = loads.get("peak_arc_pressure_pa")
    else:
        mb = summary.get("mass_balance", {})
        row["lost_share"] = mb.get("lost_share")
        row["wall_time_s"] = summary.get("wall_time_s")
        row.update(_dem_load_columns(summary))
    return row


def _dem_load_columns(summary: dict) -> dict[str, Any]:
    """Per DEM run: peak normal pressure and Finnie wear power on hood and spoon (and where), the
    receiving belt's centring offset and spill share (chutecli.analysis.liners, .belt_load)."""
    row: dict[str, Any] = {}
    peaks = (summary.get("liners") or {}).get("peaks", {})
    for zone in ZONES:
        p = peaks.get(zone)
        if not p:
            continue
        row[f"{zone}_peak_pressure_pa"] = p["normal_pressure_pa"]["peak"]
        row[f"{zone}_peak_pressure_theta_deg"] = p["normal_pressure_pa"]["theta_deg"]
        row[f"{zone}_peak_wear_power_wm2"] = p["wear_power_wm2"]["peak"]
        row[f"{zone}_peak_wear_theta_deg"] = p["wear_power_wm2"]["theta_deg"]
    belt = summary.get("belt_load")
    if belt:
        row["belt_centroid_offset_m"] = belt.get("centroid_offset_m")
        row["belt_centroid_offset_se_m"] = belt.get("centroid_offset_se_m")
        row["belt_spill_share"] = belt.get("spill_share")
    return row


def _profile(engine: str, run_dir: Path) -> Optional[pd.DataFrame]:
    if engine == "dem":
        path = run_dir / "dem_velocity.csv"
        if not path.is_file():
            return None
        t = pd.read_csv(path)
        t = t[t["n"] > 0]
        return pd.DataFrame({"zone": t["zone"], "theta_deg": t["theta_deg"], "v_mps": t["v_avg_mps"], "n": t["n"]})
    path = run_dir / "flow.csv"
    if not path.is_file():
        return None
    t = pd.read_csv(path)
    return pd.DataFrame({"zone": t["zone"], "theta_deg": t["theta_deg"], "v_mps": t["v_mps"]})


def collect(out: Path, *, errors: Optional[dict[str, Optional[str]]] = None) -> SweepResult:
    """Gather a sweep's run folders into sweep.csv, sweep_velocity.csv and the plots.

    A DEM run whose folder holds dumps but no tables (``--no-analyse`` on a cluster)
    is reduced here.  A run with no results is a row with status ``missing``.
    """
    out = Path(out)
    path = out / PLAN
    if not path.is_file():
        raise CaseError(str(out), "", f"not a chute sweep folder (no {PLAN})")
    try:
        plan = json.loads(path.read_text())
        engine, keys, entries = plan["engine"], plan["keys"], plan["runs"]
    except (ValueError, KeyError) as exc:
        raise CaseError(str(path), "", f"malformed sweep plan ({exc})") from None
    rows, profiles = [], []
    for entry in entries:
        rid = entry["id"]
        run_dir = out / "runs" / rid
        row: dict[str, Any] = {"run": rid, **{k: entry["overrides"].get(k) for k in keys}}
        err = (errors or {}).get(rid)
        summary_path = run_dir / "summary.json"
        if err is None and engine == "dem" and not summary_path.is_file() and (run_dir / "run.json").is_file():
            try:
                from chutecli.analysis.dem_reduce import reduce_run
                from chutecli.report.outputs import write_dem_outputs

                write_dem_outputs(reduce_run(run_dir))
            except (ChuteError, ValueError) as exc:
                err = f"analysis failed: {exc}"
        if err is not None:
            row.update(status="failed", error=err)
        elif not summary_path.is_file():
            row.update(status="missing", error=f"no {summary_path.relative_to(out)}")
        else:
            row.update(status="ok", error="")
            row.update(_row_from_summary(engine, json.loads(summary_path.read_text())))
            prof = _profile(engine, run_dir)
            if prof is not None:
                prof.insert(0, "run", rid)
                profiles.append(prof)
        rows.append(row)
    prof_table = pd.concat(profiles, ignore_index=True) if profiles else pd.DataFrame(columns=["run", "zone", "theta_deg", "v_mps"])
    result = SweepResult(out, engine, keys, rows, prof_table)
    result.files = write_sweep_outputs(result, plan)
    return result


def write_sweep_outputs(result: SweepResult, plan: dict) -> list[Path]:
    from chutecli.calibrate.plots import plot_sweep_output, plot_sweep_profiles
    from chutecli.report.outputs import atomic_write, write_csv

    out = result.out
    table = result.table()
    files = [write_csv(out / "sweep.csv", table), write_csv(out / "sweep_velocity.csv", result.profiles)]
    title = f"{plan.get('base_name', '')} ({result.engine})"
    for output in result.outputs:
        files.append(atomic_write(out / f"{output}.png",
                                  lambda p, o=output: plot_sweep_output(table, result.keys, o, p, title)))
    recordings = None
    try:
        from chutecli.spec.loader import load_case
        from chutecli.spec.recordings import load_recordings

        first = next(iter(plan["runs"]), None)
        if first is not None and (out / first["case"]).is_file():
            recordings = load_recordings(load_case(out / first["case"], check_recordings=False))
    except ChuteError:
        recordings = None
    for zone in sorted(set(result.profiles["zone"])) if len(result.profiles) else []:
        files.append(atomic_write(out / f"velocity_{zone}.png",
                                  lambda p, z=zone: plot_sweep_profiles(result.profiles, z, p, f"{title}: {z}", recordings)))
    return files
