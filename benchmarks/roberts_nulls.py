"""Nulls diagnosed against the analytic (Roberts) baseline: does chute name an effect where
there is none?  (issue 10: "with a Roberts baseline nulls give none or unexplained".)

    python benchmarks/roberts_nulls.py [--runs DIR ...] [--seeds 3] [--out out/roberts_nulls]
                                       [--chute-root PATH] [--record DIR] [--in-sample] [--proof DIR [--proof-only]]

Each null is ``chute synth CASE --dem-from RUN --seed K``: a DEM run *without* any effect,
sampled the way the rig records, then ``chute diagnose <null>/case.yaml`` with no ``--dem`` (the
baseline is Roberts and the discharge trajectory).  The DEM runs default to the structural
study's (``out/structural/<case>/runs/{base,seed_1,seed_2}``, benchmarks/structural_uncertainty.py).
``--chute-root`` diagnoses with another checkout of chute (e.g. the code before the model-form
term) for comparison; the synth step always uses this one.  Writes ``nulls.csv`` and
``summary.json`` (false-alarm count with a Wilson 95 % interval) to ``--record``.

Held out (the default, ``--in-sample`` to judge with the recorded terms instead): the nulls of
one operating point are diagnosed with the structural, set-up and model-form terms measured
*without* that operating point's runs - the structural study's other case and the full-scale
results (:func:`held_out_terms`) - so no null is judged by a term its own DEM runs helped to
measure.  The spoon's model-form term (the smoke cases hold the only DEM spoon) then comes
from the other feed rate alone.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Optional, Sequence

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.diagnose_proof import wilson_interval  # noqa: E402

CASES = {"smoke_transfer": "cases/diagnose/smoke_transfer.yaml", "smoke_transfer_10tph": "cases/diagnose/smoke_transfer_10tph.yaml"}


def held_out_terms(held_out: str, record: Path, structural: Path) -> dict:
    """The error model's terms measured without operating point ``held_out``'s DEM runs: the
    structural shares and the launch set-up term from the other cases' rows of the recorded study
    (``bins.csv``, ``launch.csv``), the model-form term from the full-scale results and the other
    cases' base runs."""
    import pandas as pd

    from benchmarks.structural_uncertainty import model_form, setup_shares, structural_shares, terms_from

    st = json.loads((record / "structural.json").read_text())
    bins = pd.read_csv(record / "bins.csv")
    bins = bins[bins["case"] != held_out]
    seeds = bins.variant.str.startswith("seed")
    st = {**st, "zones": structural_shares(bins[~seeds], bins[seeds]), "held_out": held_out}
    launch_csv = record / "launch.csv"
    if launch_csv.is_file():
        launch = pd.read_csv(launch_csv)
        st["setup"] = setup_shares(launch[launch["case"] != held_out])
    others = [(f"{stem} (smoke)", structural / stem / "runs" / "base", ROOT / case)
              for stem, case in CASES.items() if stem != held_out]
    mf, _ = model_form(extra=[o for o in others if (o[1] / "dem_velocity.csv").is_file()])
    mf["command"] = f"benchmarks/roberts_nulls.py held_out_terms({held_out!r})"
    return terms_from(st, mf, f"{record} without {held_out}")


def diagnose_in_process(null: Path, terms: Optional[dict]) -> dict:
    """``chute diagnose <null>/case.yaml`` (no --dem) in this process, with ``terms`` in place."""
    import contextlib

    from chutecli.analysis import uncertainty as unc
    from chutecli.analysis.diagnosis import diagnose, operating_points
    from chutecli.spec.loader import load_case
    from chutecli.spec.recordings import load_recordings

    case = load_case(null / "case.yaml")
    with unc.terms_in_place(terms) if terms is not None else contextlib.nullcontext():
        d = diagnose(operating_points([case], [load_recordings(case)], [None]))
    return {"verdict": d.verdict, "indistinguishable": d.indistinguishable,
            "tests": {"chi2_baseline": d.chi2_base, "bins": len(d.obs), "scan_p_value": d.scan_p,
                      "global_p_value": d.global_p},
            "windows": [f"{w.zone}/{w.quantity} {w.start:g}-{w.end:g} p={w.p_value:.3g}" for w in d.windows
                        if w.p_value < 0.05]}


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--structural", type=Path, default=ROOT / "out" / "structural")
    ap.add_argument("--seeds", type=int, default=2, help="synth seeds per DEM run")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "roberts_nulls")
    ap.add_argument("--chute-root", type=Path, default=ROOT)
    ap.add_argument("--record", type=Path, default=ROOT / "cases" / "diagnose" / "results" / "structural" / "roberts_nulls")
    ap.add_argument("--study", type=Path, default=ROOT / "cases" / "diagnose" / "results" / "structural",
                    help="the recorded structural study the held-out terms are measured from")
    ap.add_argument("--in-sample", action="store_true", help="judge with the recorded terms (every case's runs in them)")
    ap.add_argument("--proof", type=Path, default=None,
                    help="also diagnose the nulls a diagnose_proof run made (<PROOF>/<case>/null_s*/, their own DEM "
                         "runs with perturbed decks) against Roberts")
    ap.add_argument("--proof-only", action="store_true",
                    help="diagnose only --proof's nulls (the study's runs under --structural still give the other "
                         "operating point's base run to the held-out model-form term)")
    args = ap.parse_args(argv)
    in_process = args.chute_root == ROOT
    terms_by_case = {stem: (None if args.in_sample else held_out_terms(stem, args.study, args.structural))
                     for stem in CASES} if in_process else {}
    rows = []
    env = {**os.environ, "PYTHONPATH": str(args.chute_root)}
    for stem, case in CASES.items():
        for run in () if args.proof_only else ("base", "seed_1", "seed_2"):
            dem = args.structural / stem / "runs" / run
            if not (dem / "dem_velocity.csv").is_file():
                continue
            for k in range(1, args.seeds + 1):
                seed = 500 + k
                null = args.out / f"{stem}_{run}_s{seed}"
                if not (null / "case.yaml").is_file():
                    # the sweep's own case file of that run (synth checks the run was made from it)
                    run_case = args.structural / stem / "cases" / f"{run}.yaml"
                    subprocess.run([sys.executable, "-m", "chutecli", "-q", "synth", str(run_case), "--out", str(null),
                                    "--dem-from", str(dem), "--seed", str(seed), "--overwrite"], check=True, cwd=ROOT)
                if in_process:
                    d = diagnose_in_process(null, terms_by_case[stem])
                else:
                    diag = null / f"diagnosis_{args.chute_root.name}"
                    res = subprocess.run([sys.executable, "-m", "chutecli", "-q", "diagnose", str(null / "case.yaml"),
                                          "--out", str(diag)], cwd=args.chute_root, env=env, capture_output=True, text=True)
                    if res.returncode != 0:
                        rows.append({"case": stem, "dem_run": run, "seed": seed, "verdict": "failed", "note": res.stderr[-200:]})
                        continue
                    d = json.loads((diag / "diagnosis.json").read_text())
                group = ";".join("+".join(g) for g in d.get("indistinguishable") or [])
                rows.append({"case": stem, "dem_run": run, "seed": seed, "verdict": d["verdict"],
                             "explained": d.get("explained", ""), "group": group,
                             "chi2_baseline": round(d["tests"]["chi2_baseline"], 2), "bins": d["tests"]["bins"],
                             "scan_p": d["tests"]["scan_p_value"], "global_p": d["tests"]["global_p_value"],
                             "windows": "; ".join(d.get("windows", []))})
                print(rows[-1], flush=True)
    if args.proof is not None and in_process:
        for stem in CASES:
            for null in sorted((args.proof / stem).glob("null_s*")):
                if not ((null / "case.yaml").is_file() and (null / "truth.json").is_file()):
                    continue
                truth = json.loads((null / "truth.json").read_text())
                d = diagnose_in_process(null, terms_by_case[stem])
                group = ";".join("+".join(g) for g in d.get("indistinguishable") or [])
                rows.append({"case": stem, "dem_run": f"proof:{null.name}", "seed": truth.get("seed"),
                             "verdict": d["verdict"], "group": group,
                             "chi2_baseline": round(d["tests"]["chi2_baseline"], 2), "bins": d["tests"]["bins"],
                             "scan_p": d["tests"]["scan_p_value"], "global_p": d["tests"]["global_p_value"],
                             "windows": "; ".join(d.get("windows", []))})
                print(rows[-1], flush=True)
    ok = [r for r in rows if r["verdict"] != "failed"]
    named = [r for r in ok if r["verdict"] not in ("none", "unexplained") and not (r["verdict"] == "ambiguous" and r.get("explained") is False)]
    lo, hi = wilson_interval(len(named), len(ok))
    summary = {"command": "python benchmarks/roberts_nulls.py " + shlex.join(argv if argv is not None else sys.argv[1:]),
               "chute_root": str(args.chute_root),
               "terms": ("recorded (in-sample)" if args.in_sample else "held out: each case's nulls judged with terms "
                         "measured without its runs") if in_process else "that checkout's own",
               "nulls": len(ok), "named_an_effect": len(named),
               "rate": len(named) / len(ok) if ok else None, "wilson95": [lo, hi],
               "verdicts": {v: sum(r["verdict"] == v for r in ok) for v in sorted({r["verdict"] for r in ok})}}
    args.record.mkdir(parents=True, exist_ok=True)
    tag = ("_in_sample" if args.in_sample else "") if in_process else f"_{args.chute_root.name}"
    with open(args.record / f"nulls{tag}.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=sorted({k for r in rows for k in r}))
        w.writeheader()
        w.writerows(rows)
    (args.record / f"summary{tag}.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
