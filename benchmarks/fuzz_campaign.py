"""Mutation-fuzz campaign: shipped cases, mutated, through chute's commands in-process.

Each mutant is one shipped case with one to three random changes (a number replaced by
``.inf``, ``nan``, 0, a negative, 1e30, 1e308, 5e-4, a tiny or huge value; a value
swapped for another type; a key deleted; an angle pushed to or past its extremes; a
hostile string).  Every mutant goes through ``chute check`` (click's CliRunner,
in-process).  A mutant that ``check`` accepts then goes through what ``flow`` and
``trajectory`` compute (the library calls behind them: Roberts' flow with its table and
summary, every trajectory method with its table), and, every ``--cli-every``-th of them,
through the ``flow``, ``trajectory``, ``compare`` and ``diagnose`` commands themselves
with their outputs in a temporary folder (writing the plots costs about a second a
command, so not every mutant can take that path on a shared 2-core machine).

An outcome is one of: exit 0, a refusal (exit 2 with a one-line message) or a bug (any
other exit status, or an uncaught exception).  The campaign passes when there are no
bugs.  Run::

    nice -n 10 .venv/bin/python benchmarks/fuzz_campaign.py --mutants 10000 --cli-every 10 --slow-every 40

It prints the counts per command and outcome and the first traceback of each distinct
crash site (file:line of the innermost chute frame).
"""

from __future__ import annotations

import argparse
import copy
import random
import signal
import sys
import tempfile
import time
import traceback
from collections import Counter, defaultdict
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from click.testing import CliRunner  # noqa: E402

from chutecli.cli.main import cli  # noqa: E402
from tests.fuzz_trees import parent, walk  # noqa: E402

#: The cases mutated: the hood case of the paper's Table 2, a spoon, trajectories and the DEM smoke case.
SEED_CASES = (
    "cases/uow_hood_2mps_5tph.yaml",
    "cases/uow_hood_2mps_28tph.yaml",
    "cases/uow_spoon_2mps.yaml",
    "cases/uow_spoon_3mps_B.yaml",
    "cases/uow_trajectory_1mps.yaml",
    "cases/uow_trajectory_5mps.yaml",
    "cases/smoke_hood.yaml",
)

SPECIAL_NUMBERS = (
    float("inf"), float("-inf"), float("nan"), 0, 0.0, -1.0, -0.5, 1e30, -1e30, 1e308, 5e-4, 1e-12, 1e-300,
    1e6, 1e12, 2**31, 2**63, -(2**63), 360, -360, 180, 90, -90, 179.999, 1e-9, 1.0, 0.999999, 1.5,
)
HOSTILE_STRINGS = (
    "", " ", "x\nshell touch PWNED", "a & b", "$(reboot)", "#", "∞", "a" * 5000, "belt\n", "0.3", "..", "/etc/passwd",
)
OTHER_TYPES = (None, True, False, "text", [], [1, 2], {}, {"a": 1}, [[[]]])


def mutate(data: dict, rng: random.Random) -> tuple[dict, list[str]]:
    """One to three random changes to a parsed case; returns the mutant and what was done."""
    out = copy.deepcopy(data)
    notes = []
    for _ in range(rng.choice((1, 1, 1, 2, 3))):
        nodes = [(p, v) for p, v in walk(out) if p]
        numbers = [(p, v) for p, v in nodes if isinstance(v, (int, float)) and not isinstance(v, bool)]
        path, value = rng.choice(numbers if numbers and rng.random() < 0.7 else nodes)
        kind = rng.random()
        if isinstance(value, (int, float)) and not isinstance(value, bool) and kind < 0.75:
            if rng.random() < 0.6:
                new = rng.choice(SPECIAL_NUMBERS)
            else:
                new = value * rng.choice((-1, 0.5, 2, 10, 100, 1e-3, 1e3, 1.0001, 0.9999)) + rng.choice((0, 0, 1, -1))
            parent(out, path)[path[-1]] = new
            notes.append(f"{_show(path)}={new!r}")
        elif kind < 0.85:
            new = rng.choice(OTHER_TYPES + HOSTILE_STRINGS)
            parent(out, path)[path[-1]] = copy.deepcopy(new)
            notes.append(f"{_show(path)}={new!r:.40}")
        elif kind < 0.95:
            del parent(out, path)[path[-1]]
            notes.append(f"del {_show(path)}")
        else:
            # A hostile key beside the chosen one (liner names and section keys reach decks and paths).
            node = parent(out, path)
            if isinstance(node, dict):
                key = rng.choice(HOSTILE_STRINGS)
                node[key] = copy.deepcopy(value)
                notes.append(f"add key {key!r:.40} under {_show(path[:-1])}")
    return out, notes


def _show(path) -> str:
    return ".".join(str(p) for p in path) or "<top>"


def _absolute_recordings(data: dict, case_path: Path) -> dict:
    for rec in data.get("recordings") or []:
        if isinstance(rec, dict) and isinstance(rec.get("file"), str) and rec["file"] and not Path(rec["file"]).is_absolute():
            rec["file"] = str((case_path.parent / rec["file"]).resolve())
    return data


def crash_site(exc_info) -> str:
    """``ExceptionType at file:line`` of the innermost frame inside chutecli."""
    tb = traceback.extract_tb(exc_info[2])
    ours = [f for f in tb if "chutecli" in f.filename] or tb
    f = ours[-1] if ours else None
    where = f"{Path(f.filename).relative_to(ROOT) if ROOT in Path(f.filename).parents else f.filename}:{f.lineno}" if f else "?"
    return f"{exc_info[0].__name__} at {where}"


class Campaign:
    def __init__(self, workdir: Path):
        self.runner = CliRunner()
        self.workdir = workdir
        self.counts: Counter = Counter()
        self.sites: dict[str, list] = defaultdict(list)
        self.multiline: list[str] = []
        #: Why the commands after check refused (check itself refuses most mutants by design).
        self.refusals: Counter = Counter()

    def library(self, case_path: Path, mutant_notes: list[str]) -> None:
        """What ``flow`` and ``trajectory`` compute, without writing outputs."""
        from chutecli.errors import CaseError
        from chutecli.predict.trajectory import study_trajectories
        from chutecli.predict.transfer import predict_flow
        from chutecli.spec.loader import load_case
        from chutecli.spec.recordings import load_recordings

        case = load_case(case_path)
        recordings = load_recordings(case)
        for name, job in (("flow (library)", lambda: predict_flow(case, recordings=recordings)),
                          ("trajectory (library)", lambda: study_trajectories(case, recordings=recordings))):
            if name.startswith("flow") and case.hood is None and case.spoon is None:
                continue
            try:
                result = job()
                result.table()
                result.summary()
                self.counts[(name, "ok")] += 1
            except CaseError:
                self.counts[(name, "refused")] += 1
            except Exception:  # noqa: BLE001 - every other exception is what the campaign counts
                exc_info = sys.exc_info()
                site = crash_site(exc_info)
                self.counts[(name, "bug")] += 1
                if len(self.sites[site]) < 3:
                    self.sites[site].append((name, mutant_notes, "".join(traceback.format_exception(*exc_info))[-1500:]))

    def run(self, command: str, args: list[str], mutant_notes: list[str]) -> int:
        result = self.runner.invoke(cli, [command, *args], catch_exceptions=True)
        code = result.exit_code
        if result.exception is not None and not isinstance(result.exception, SystemExit):
            site = crash_site(result.exc_info)
            self.counts[(command, "bug")] += 1
            if len(self.sites[site]) < 3:
                self.sites[site].append((command, mutant_notes, "".join(traceback.format_exception(*result.exc_info))[-1500:]))
            return -1
        if code == 0:
            self.counts[(command, "ok")] += 1
        elif code == 2:
            self.counts[(command, "refused")] += 1
            message = [ln for ln in result.output.strip().splitlines() if ln.strip()]
            if command != "check" and message:
                self.refusals[(command, message[-1].split(": ", 2)[-1][:120])] += 1
            if len(message) != 1 and len(self.multiline) < 10:
                self.multiline.append(f"{command} {mutant_notes}: {result.output[-400:]!r}")
        else:
            self.counts[(command, f"exit {code}")] += 1
            site = f"exit {code} from {command}: {result.output.strip().splitlines()[-1:]}"
            if len(self.sites[site]) < 3:
                self.sites[site].append((command, mutant_notes, result.output[-800:]))
        return code


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--mutants", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=12)
    parser.add_argument("--cli-every", type=int, default=1,
                        help="run the flow and trajectory commands on every N-th mutant that check accepts")
    parser.add_argument("--slow-every", type=int, default=0,
                        help="also run compare and diagnose on every N-th mutant that check accepts (0: never)")
    parser.add_argument("--time-limit", type=float, default=0, help="stop after this many seconds (0: no limit)")
    parser.add_argument("--start", type=int, default=0, metavar="I",
                        help="begin at mutant number I (the mutants before it are made and skipped, so a campaign "
                             "stopped by --time-limit or a signal is continued with the --start it printed)")
    parser.add_argument("--shard", default="0/1", metavar="K/N",
                        help="take only the mutants whose number is K modulo N (every shard makes the same "
                             "mutants from --seed, so N processes with K = 0..N-1 share one campaign)")
    args = parser.parse_args(argv)
    shard, n_shards = (int(v) for v in args.shard.split("/"))
    if not 0 <= shard < n_shards:
        parser.error("--shard K/N needs 0 <= K < N")
    rng = random.Random(args.seed)
    seeds = {name: yaml.safe_load((ROOT / name).read_text()) for name in SEED_CASES}
    t0 = time.perf_counter()
    accepted = 0
    stopped = None  # the first mutant not run, when the campaign stopped early
    stop_asked = []
    for sig in (signal.SIGTERM, signal.SIGINT):  # finish the mutant under way, then report (chute's commands
        signal.signal(sig, lambda *_: stop_asked.append(True))  # would take a KeyboardInterrupt as their own)
    with tempfile.TemporaryDirectory(prefix="chute_fuzz_") as tmp:
        campaign = Campaign(Path(tmp))
        done = 0
        for i in range(args.mutants):
            name = rng.choice(SEED_CASES)
            mutant, notes = mutate(_absolute_recordings(copy.deepcopy(seeds[name]), ROOT / name), rng)
            if i < args.start or i % n_shards != shard:
                continue
            if stop_asked or (args.time_limit and time.perf_counter() - t0 > args.time_limit):
                stopped = i
                break
            path = Path(tmp) / f"m{i}.yaml"
            try:
                path.write_text(yaml.safe_dump(mutant, allow_unicode=True))
            except (yaml.YAMLError, ValueError):
                continue
            if done % 500 == 0 and done:  # before the mutant: "next" is where a stopped campaign would resume
                print(f"{done} mutants, {time.perf_counter() - t0:.0f} s (next: mutant {i})", file=sys.stderr, flush=True)
            notes = [name] + notes
            done += 1
            if campaign.run("check", [str(path)], notes) != 0:
                continue
            accepted += 1
            campaign.library(path, notes)
            if accepted % args.cli_every == 0:
                campaign.run("flow", [str(path), "--out", f"{tmp}/out_flow_{i}"], notes)
                campaign.run("trajectory", [str(path), "--out", f"{tmp}/out_traj_{i}"], notes)
            if args.slow_every and accepted % args.slow_every == 0:
                campaign.run("compare", [str(path), "--out", f"{tmp}/out_cmp_{i}"], notes)
                campaign.run("diagnose", [str(path), "--out", f"{tmp}/out_diag_{i}"], notes)
    elapsed = time.perf_counter() - t0
    print(f"mutants: {done} (seed {args.seed}, shard {args.shard}, from mutant {args.start}), accepted by check: "
          f"{accepted}, {elapsed:.0f} s wall; commands on every {args.cli_every}-th accepted, compare/diagnose on "
          f"every {args.slow_every or 'no'}-th")
    if stopped is not None:
        print(f"STOPPED EARLY before mutant {stopped}: continue with --start {stopped}")
    for (command, outcome), n in sorted(campaign.counts.items()):
        print(f"  {command:10s} {outcome:8s} {n}")
    bugs = sum(n for (c, o), n in campaign.counts.items() if o not in ("ok", "refused"))
    print(f"uncaught exceptions or unexpected exit statuses: {bugs}; distinct sites: {len(campaign.sites)}")
    for site, examples in campaign.sites.items():
        print(f"\n=== {site} ({len(examples)} shown)")
        for command, notes, text in examples[:1]:
            print(f"  {command} {notes}\n{text}")
    if campaign.refusals:
        print("\nwhy commands after check refused:")
        for (command, why), n in campaign.refusals.most_common(12):
            print(f"  {command:10s} {n:5d}  {why}")
    if campaign.multiline:
        print("\nrefusals not on one line:")
        for m in campaign.multiline:
            print("  " + m)
    return 1 if bugs or campaign.multiline else 0


if __name__ == "__main__":
    raise SystemExit(main())
