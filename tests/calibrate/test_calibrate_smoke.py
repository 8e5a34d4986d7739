"""A real, tiny calibration on LIGGGHTS (about 200 coarse spheres, three short runs).

The "measurement" is the recorded smoke run at restraint 0.5
(tests/data/bench_runs/README.md: the same deck, 1 process, so LIGGGHTS repeats it
exactly).  Bracketing with 0.5 and 1 then has to give back 0.5 from every quantity
that can tell the two apart - the paper's interpolation, on the real engine - and the
confirming run at 0.5 has to reproduce the measurement (errors within the 6 digits
the measured file keeps).
"""

from __future__ import annotations

import hashlib
import json
import shutil

import pandas as pd
import pytest
from click.testing import CliRunner

from chutecli.cli.main import cli
from chutecli.spec.loader import load_case
from tests.conftest import CASES

pytestmark = [
    pytest.mark.dem,
    pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS is not installed (make setup installs it)"),
]
SMOKE = CASES / "calibration" / "smoke_slump.yaml"
# chute bench slump cases/calibration/smoke_slump.yaml --set material.restraint=0.5 (the recorded run)
MEASURED = """# the recorded smoke run at restraint 0.5, all its dumps (tests/data/bench_runs/README.md)
quantity,value,uncertainty
heap_diameter_m,0.124354,0.0005
heap_height_m,0.0278573,0.0005
heap_time_s,0.374422,0.01
"""


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cal")
    measured = tmp / "measured.csv"
    measured.write_text(MEASURED)
    digest = hashlib.sha256(SMOKE.read_bytes()).hexdigest()
    out = tmp / "out"
    res = CliRunner().invoke(cli, ["calibrate", "slump", str(SMOKE), "--measured", str(measured), "--out", str(out),
                                   "--parameter", "material.restraint", "--values", "0.5,1", "--seeds", "1",
                                   "--refine", "0", "--jobs", "2"])
    assert res.exit_code == 0, res.output
    assert hashlib.sha256(SMOKE.read_bytes()).hexdigest() == digest  # the input case is never touched
    return out, res.output


def test_outputs_and_logs(calibrated):
    out, _ = calibrated
    for name in ("calibration.json", "calibration.csv", "calibration.png", "smoke_slump_calibrated.yaml"):
        assert (out / name).is_file(), name
    for run in ("restraint_0.5", "restraint_1", "confirm_restraint_0.5"):
        for name in ("in.bench", "screen.log", "log.liggghts", "run.json", "bench.json", "heap_series.csv"):
            assert (out / "runs" / run / name).is_file(), (run, name)
    table = pd.read_csv(out / "calibration.csv")
    assert set(table.run) == {"bracket", "confirm"} and len(table) == 3 * 3


def test_interpolation_gives_back_the_measured_run(calibrated):
    out, output = calibrated
    s = json.loads((out / "calibration.json").read_text())
    assert s["parameter"] == "material.restraint" and s["bracket"] == [0.5, 1.0]
    used = s["overall"]["used"]
    assert used, s["quantities"]
    for name in used:
        q = s["quantities"][name]
        assert q["parameter"] == pytest.approx(0.5, abs=2e-3)
        sims = {p["parameter"]: p["value"] for p in q["simulated"]}
        assert q["sensitivity"] == pytest.approx((sims[1.0] - sims[0.5]) / 0.5, rel=1e-9)
        assert sims[0.5] == pytest.approx(q["measured"], rel=1e-5)  # LIGGGHTS repeats the recorded run
    assert s["overall"]["parameter"] == pytest.approx(0.5, abs=2e-3)
    # the confirming run at 0.5 is the measured run again
    for name, err in s["confirm"]["error_pct"].items():
        assert abs(err) < 1e-2, (name, err)
    assert "overall material.restraint = 0.5" in output and "confirming run" in output


def test_calibrated_case_loads_with_the_value(calibrated):
    out, _ = calibrated
    case = load_case(out / "smoke_slump_calibrated.yaml")
    s = json.loads((out / "calibration.json").read_text())
    assert case.material.restraint == s["overall"]["parameter"]
    original = load_case(SMOKE)
    assert case.calibration == original.calibration and case.material.particle_friction == original.material.particle_friction
    assert (out / "smoke_slump_calibrated.yaml").read_text().startswith("# Written by chute calibrate slump")


@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_ctrl_c_stops_every_parallel_run(tmp_path, signal_name):
    """SIGINT (Ctrl-C) or SIGTERM (kill, a batch system) to `chute calibrate ... --jobs 2`
    stops both LIGGGHTS runs, says so in one line (exit 3) and keeps their logs; no engine
    outlives it."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from chutecli.spec.overrides import with_overrides, write_case

    measured = tmp_path / "m.csv"
    measured.write_text(MEASURED)
    out = tmp_path / "out"
    # a run twenty times longer than the smoke test's, so that on a free machine both are
    # still running when the signal comes (the smoke runs themselves take about a second)
    smoke = load_case(SMOKE)
    long_case = write_case(with_overrides(smoke, {"calibration.slump.duration_s": 20 * smoke.calibration.slump.duration_s}),
                           tmp_path / "long_slump.yaml", recordings_from=SMOKE.parent)
    proc = subprocess.Popen([sys.executable, "-m", "chutecli", "calibrate", "slump", str(long_case), "--measured", str(measured),
                             "--out", str(out), "--parameter", "material.restraint", "--values", "0.5,1",
                             "--seeds", "1", "--jobs", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    # the calibration is built beside out (.out.new-*) and each run beside its own folder
    running = [f"runs/.{r}.new-*/screen.log" for r in ("restraint_0.5", "restraint_1")]
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not all(list(tmp_path.glob(f".out.new-*/{p}")) for p in running):
        time.sleep(0.2)
    time.sleep(2.0)  # well into both runs
    proc.send_signal(getattr(signal, signal_name))
    output, _ = proc.communicate(timeout=60)
    assert proc.returncode == 3, output
    assert "interrupted" in output and "Traceback" not in output
    # out was new, so the interrupted calibration is kept there, each run with its logs
    logs = [out / "runs" / r / "screen.log" for r in ("restraint_0.5", "restraint_1")]
    assert all("LIGGGHTS" in p.read_text() for p in logs)
    pids = subprocess.run(["pgrep", "-x", "liggghts"], capture_output=True, text=True).stdout.split()
    ours = []
    for pid in pids:
        try:
            if os.path.realpath(f"/proc/{pid}/cwd").startswith(os.path.realpath(tmp_path)):
                ours.append(pid)
        except OSError:
            pass
    assert ours == []
    assert not (out / "calibration.json").exists()  # nothing half-written
