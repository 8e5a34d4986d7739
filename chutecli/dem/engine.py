"""Run LIGGGHTS: a template that writes a run's inputs and reads its results, and a
profile that knows how to start the binary on this machine.

Modelled on ASE's file-I/O calculators (``ase/calculators/genericfileio.py``): the
:class:`TransferTemplate` knows nothing of processes, the :class:`EngineProfile`
nothing of chutes.  The engine is found from an explicit path, then the
``CHUTE_LIGGGHTS`` environment variable, then ``PATH``; it runs as a subprocess
from an argument list (no shell), under ``mpirun`` when more than one process is
asked for, so a run that outgrows one machine goes to an MPI cluster unchanged.
Its screen output goes to ``screen.log`` (unbuffered: some LIGGGHTS errors reach only
the screen), its own log to ``log.liggghts``.
"""

from __future__ import annotations

import json
import logging
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Sequence

from chutecli import __version__
from chutecli.errors import EngineError, OutputExistsError

log = logging.getLogger("chutecli")

ENGINE_ENV = "CHUTE_LIGGGHTS"
ENGINE_NAMES = ("liggghts", "lmp_liggghts")
INSTALL_HINT = "install it with 'apt-get install liggghts' (Debian), or give --engine PATH or set CHUTE_LIGGGHTS"
DECK_NAME = "in.transfer"
SCREEN_LOG = "screen.log"
ENGINE_LOG = "log.liggghts"
MANIFEST = "run.json"

# A thermo line: step, time, atoms, the three check/timestep/gran fractions, sink mass
# and count, cpu.  Read by position in the deck's own thermo_style.
_THERMO = re.compile(r"^\s*(\d+)\s+([-+0-9.eE]+)\s+(\d+)\s+([-+0-9.eE]+)\s+([-+0-9.eE]+)\s+([-+0-9.eE]+)"
                     r"\s+([-+0-9.eE]+)\s+([-+0-9.eE]+)\s+([-+0-9.eE]+)\s*$")
_INSERTED = re.compile(r"a total of (\d+) particle templates \(mass ([-+0-9.eE]+)\) inserted so far")


@dataclass
class Progress:
    """What the engine has said so far about its run."""

    duration_s: float
    sim_time_s: float = 0.0
    atoms: int = 0
    rayleigh_fraction: float = 0.0
    hertz_fraction: float = 0.0
    skin_fraction: float = 0.0
    delivered_kg: float = 0.0
    delivered_count: int = 0
    inserted_count: int = 0
    inserted_kg: float = 0.0
    started: float = field(default_factory=time.monotonic)
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def feed(self, line: str) -> bool:
        """Take one screen line; True when it moved the simulated time."""
        m = _THERMO.match(line)
        if m:
            self.sim_time_s = float(m.group(2))
            self.atoms = int(m.group(3))
            self.rayleigh_fraction, self.hertz_fraction, self.skin_fraction = (float(m.group(i)) for i in (4, 5, 6))
            self.delivered_kg, self.delivered_count = float(m.group(7)), int(float(m.group(8)))
            return True
        m = _INSERTED.search(line)
        if m:
            self.inserted_count, self.inserted_kg = int(m.group(1)), float(m.group(2))
        elif "ERROR" in line:
            self.errors.append(line.strip())
        elif line.startswith("WARNING"):
            self.warnings.append(line.strip())
        return False

    @property
    def fraction(self) -> float:
        return min(1.0, self.sim_time_s / self.duration_s) if self.duration_s > 0 else 0.0

    @property
    def eta_s(self) -> Optional[float]:
        if self.fraction <= 0.01:
            return None
        elapsed = time.monotonic() - self.started
        return elapsed * (1 - self.fraction) / self.fraction

    def line(self) -> str:
        eta = self.eta_s
        bar = "#" * int(30 * self.fraction)
        eta_text = f"ETA {eta:5.0f} s" if eta is not None else "ETA    ? s"
        return (f"[{bar:<30s}] t = {self.sim_time_s:6.3f} / {self.duration_s:g} s  "
                f"{self.atoms:7d} particles  {eta_text}")


@dataclass(frozen=True)
class EngineProfile:
    """How to run LIGGGHTS on this machine."""

    executable: Path
    n_procs: int = 1
    mpirun: Optional[Path] = None
    hostfile: Optional[Path] = None
    timeout_s: Optional[float] = None

    @classmethod
    def find(cls, explicit: Optional[str | Path] = None, *, n_procs: int = 1, hostfile: Optional[Path] = None,
             timeout_s: Optional[float] = None) -> "EngineProfile":
        """Locate the engine: explicit path, then $CHUTE_LIGGGHTS, then PATH."""
        candidates: list[tuple[str, str]] = []
        if explicit:
            candidates.append(("--engine", str(explicit)))
        elif os.environ.get(ENGINE_ENV):
            candidates.append((ENGINE_ENV, os.environ[ENGINE_ENV]))
        else:
            candidates.extend(("PATH", name) for name in ENGINE_NAMES)
        for origin, name in candidates:
            found = shutil.which(name)
            if found:
                exe = Path(found)
                break
        else:
            origin, name = candidates[0]
            where = f"{name!r} from {origin}" if origin != "PATH" else "'liggghts' on PATH"
            raise EngineError(f"LIGGGHTS not found ({where}): {INSTALL_HINT}")
        mpirun = None
        if n_procs > 1 or hostfile is not None:
            found = shutil.which("mpirun")
            if not found:
                raise EngineError("mpirun not found for a parallel run: install it with 'apt-get install openmpi-bin'")
            mpirun = Path(found)
        if hostfile is not None and not Path(hostfile).is_file():
            raise EngineError(f"hostfile not found: {hostfile}")
        return cls(exe, n_procs, mpirun, Path(hostfile) if hostfile else None, timeout_s)

    def argv(self, deck: str) -> list[str]:
        engine = [str(self.executable), "-in", deck]
        if self.mpirun is None:
            return engine
        cmd = [str(self.mpirun)]
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            cmd.append("--allow-run-as-root")
        cmd += ["-np", str(self.n_procs)]
        if self.hostfile is not None:
            cmd += ["--hostfile", str(self.hostfile)]
        return cmd + engine

    def run(self, directory: Path, deck: str, progress: Progress,
            on_progress: Optional[Callable[[Progress], None]] = None) -> int:
        """Run the deck in ``directory``; screen output to screen.log; returns the exit code.

        Ctrl-C stops the engine (SIGINT, then SIGTERM, then SIGKILL) and keeps its logs.
        """
        argv = self.argv(deck)
        stdbuf = shutil.which("stdbuf")
        if stdbuf:
            argv = [stdbuf, "-o0", "-e0"] + argv  # some errors reach only the screen: keep it unbuffered
        log.info("running %s in %s", " ".join(argv), directory)
        screen = open(directory / SCREEN_LOG, "w", encoding="utf-8", buffering=1)  # line-buffered: a live log
        try:
            proc = subprocess.Popen(
                argv, cwd=directory, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                encoding="utf-8", errors="replace",  # the engine's error paths can print stray bytes
                bufsize=1, start_new_session=True,
            )
        except OSError as exc:
            screen.close()
            raise EngineError(f"could not start {argv[0]}: {exc}") from None
        deadline = None if self.timeout_s is None else time.monotonic() + self.timeout_s
        try:
            assert proc.stdout is not None
            for line in proc.stdout:
                screen.write(line)
                if progress.feed(line) and on_progress is not None:
                    on_progress(progress)
                if deadline is not None and time.monotonic() > deadline:
                    _stop(proc)
                    raise EngineError(f"the engine ran past its {self.timeout_s:g} s timeout; logs kept in {directory}")
            return proc.wait()
        except KeyboardInterrupt:
            _stop(proc)
            raise EngineError(f"interrupted: the engine was stopped; logs kept in {directory}") from None
        finally:
            screen.close()


def _stop(proc: subprocess.Popen) -> None:
    for sig, wait in ((signal.SIGINT, 5), (signal.SIGTERM, 5), (signal.SIGKILL, 5)):
        if proc.poll() is not None:
            return
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue


def describe_failure(directory: Path, progress: Progress, returncode: int) -> Optional[str]:
    """Why a run failed, in one line, or None when it did not."""
    if progress.errors:
        return progress.errors[0]
    if returncode != 0:
        return f"the engine exited with status {returncode}; see {directory / SCREEN_LOG}"
    ts = [w for w in progress.warnings if "time" in w.lower() and "step" in w.lower()]
    if ts:
        return f"time step warning from the engine: {ts[0]}"
    return None


def run_and_record(profile: "EngineProfile", directory: Path, deck: str, manifest: dict, duration_s: float,
                   what: str, on_progress=None, extra: tuple[str, ...] = ()) -> dict:
    """Run ``deck`` in ``directory``, add the outcome to its manifest, fail in one line.

    The manifest gains the argument list, engine, exit code, wall time, insertion counts,
    final particle count, simulated time and the engine's first warnings (plus
    the ``extra`` attributes of the progress); a failed or short run raises :class:`EngineError` naming
    ``what`` and keeping the logs.
    """
    import time

    progress = Progress(duration_s=duration_s)
    t0 = time.monotonic()
    code = profile.run(directory, deck, progress, on_progress)
    wall = time.monotonic() - t0
    manifest.update({
        "argv": profile.argv(deck),
        "engine": str(profile.executable),
        "exit_code": code,
        "wall_time_s": wall,
        "inserted_count": progress.inserted_count,
        "inserted_kg": progress.inserted_kg,
        **{k: getattr(progress, k) for k in extra},
        "final_atoms": progress.atoms,
        "sim_time_s": progress.sim_time_s,
        "engine_warnings": progress.warnings[:20],
    })
    write_manifest(directory, manifest)
    why = describe_failure(directory, progress, code)
    if why is not None:
        raise EngineError(f"{what} failed: {why} (logs in {directory / SCREEN_LOG}, {directory / ENGINE_LOG})")
    if progress.sim_time_s < 0.999 * duration_s - 1e-9:
        raise EngineError(f"{what} stopped at t = {progress.sim_time_s:g} s of {duration_s:g} s "
                          f"(logs in {directory / SCREEN_LOG})")
    return manifest


def write_manifest(directory: Path, data: dict) -> Path:
    path = directory / MANIFEST
    path.write_text(json.dumps({"chute_version": __version__, "python": sys.version.split()[0], **data}, indent=2) + "\n")
    return path


def read_manifest(directory: Path) -> dict:
    path = Path(directory) / MANIFEST
    if not path.is_file():
        raise EngineError(f"{directory}: not a chute DEM run (no {MANIFEST})")
    return json.loads(path.read_text())


def prepare_directory(directory: Path, *, overwrite: bool = False) -> None:
    """A run directory never silently overwrites an earlier result."""
    if directory.exists() and any(directory.iterdir()):
        if not overwrite:
            raise OutputExistsError(f"{directory} already holds files; choose a new --out or pass --overwrite")
        for name in (DECK_NAME, SCREEN_LOG, ENGINE_LOG, MANIFEST):
            (directory / name).unlink(missing_ok=True)
        for sub in ("dumps", "meshes", "particles"):
            shutil.rmtree(directory / sub, ignore_errors=True)
    directory.mkdir(parents=True, exist_ok=True)


def argv_text(argv: Sequence[str]) -> str:
    return " ".join(argv)
