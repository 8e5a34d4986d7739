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

import contextlib
import logging
import math
import os
import re
import shutil
import signal
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, Optional

from chutecli.dem.manifest import MANIFEST, RunManifest, read_manifest, write_manifest  # noqa: F401 (re-exported)
from chutecli.errors import EngineError, OptionError
from chutecli.io import output_folder, retarget

log = logging.getLogger("chutecli")

ENGINE_ENV = "CHUTE_LIGGGHTS"
ENGINE_NAMES = ("liggghts", "lmp_liggghts")
#: The option that names the executable on every command.
ENGINE_OPTION = "--liggghts"
INSTALL_HINT = "install it with 'apt-get install liggghts' (Debian), or give --liggghts PATH or set CHUTE_LIGGGHTS"
DECK_NAME = "in.transfer"
SCREEN_LOG = "screen.log"
ENGINE_LOG = "log.liggghts"

_INSERTED = re.compile(r"a total of (\d+) particle templates \(mass ([-+0-9.eE]+)\) inserted so far")
_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

#: Thermo columns by the names LIGGGHTS prints in the header of a ``thermo_style custom``
#: block (``f_ts[1]`` prints as ``ts[1]``, ``c_ke`` as ``ke``), and the Progress attribute each
#: fills.  A deck's own columns are read by name, never by position: the transfer deck
#: prints the sink's mass and count, the bench deck kinetic energy and a mass variable.
THERMO_COLUMNS = {
    "Time": ("sim_time_s", float),
    "Atoms": ("atoms", int),
    "ts[1]": ("rayleigh_fraction", float),
    "ts[2]": ("hertz_fraction", float),
    "ts[3]": ("skin_fraction", float),
    "sink[1]": ("delivered_kg", float),
    "sink[2]": ("delivered_count", lambda text: int(float(text))),
    "ke": ("kinetic_energy_j", float),
    "mass_all": ("thermo_mass_kg", float),
    "mass_hopper": ("thermo_mass_kg", float),
}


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
    kinetic_energy_j: float = 0.0
    #: The bench deck's mass variable (all particles in a slump, those in the hopper).
    thermo_mass_kg: float = 0.0
    inserted_count: int = 0
    inserted_kg: float = 0.0
    started: float = field(default_factory=time.monotonic)
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: Column names of the thermo block being printed (from its ``Step ...`` header line).
    thermo_header: list[str] = field(default_factory=list)

    def feed(self, line: str) -> bool:
        """Take one screen line; True when it moved the simulated time.

        A line starting with ``Step`` is a thermo header: its names say which column is
        which in the rows that follow (:data:`THERMO_COLUMNS`).
        """
        fields = line.split()
        if fields and fields[0] == "Step":
            self.thermo_header = fields
            return False
        if self.thermo_header and len(fields) == len(self.thermo_header) and all(_NUMBER.match(f) for f in fields):
            for name, text in zip(self.thermo_header, fields):
                target = THERMO_COLUMNS.get(name)
                if target is not None:
                    setattr(self, target[0], target[1](text))
            return "Time" in self.thermo_header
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


def check_timeout(timeout_s: Optional[float], option: str = "--timeout") -> Optional[float]:
    """A wall-clock limit must be a finite number of seconds above 0 (None: no limit)."""
    if timeout_s is None:
        return None
    if not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and timeout_s > 0):
        raise OptionError(option, f"expected a finite number of seconds > 0, got {timeout_s!r}")
    return float(timeout_s)


def _executable(path: Path, origin: str) -> Path:
    """``path`` made absolute, or an :class:`EngineError` saying whether it is missing or not executable."""
    path = path.expanduser()
    if not path.exists():
        raise EngineError(f"LIGGGHTS not found: {str(path)!r} from {origin} does not exist; {INSTALL_HINT}")
    if not path.is_file() or not os.access(path, os.X_OK):
        what = "a folder" if path.is_dir() else "not executable"
        raise EngineError(f"LIGGGHTS at {str(path)!r} from {origin} is {what}: give the engine binary "
                          f"(chmod +x it if it is one)")
    return path.resolve()


def _on_path(name: str, origin: str) -> Optional[Path]:
    """``name`` looked up on PATH: the absolute executable, None when PATH has no file of that name,
    an :class:`EngineError` when it has one that is not executable."""
    found = shutil.which(name)
    if found:
        return Path(found).resolve()
    for folder in os.environ.get("PATH", "").split(os.pathsep):
        candidate = Path(folder or ".") / name
        if candidate.is_file():
            raise EngineError(f"LIGGGHTS {name!r} ({origin}) found at {candidate} but it is not executable")
    return None


@dataclass(frozen=True)
class EngineProfile:
    """How to run LIGGGHTS on this machine (every path absolute)."""

    executable: Path
    n_procs: int = 1
    mpirun: Optional[Path] = None
    hostfile: Optional[Path] = None
    timeout_s: Optional[float] = None

    @classmethod
    def find(cls, explicit: Optional[str | Path] = None, *, n_procs: int = 1, hostfile: Optional[Path] = None,
             timeout_s: Optional[float] = None) -> "EngineProfile":
        """Locate the engine: explicit path, then $CHUTE_LIGGGHTS, then PATH.

        A name with a folder in it (``./bin/liggghts``) is taken as a path and made
        absolute here, so the run (which starts in the run folder) finds the same file;
        a bare name is looked up on PATH.

        Raises
        ------
        EngineError
            Not found, or found but not executable (said apart); mpirun or the hostfile
            missing for a parallel run.
        OptionError
            ``timeout_s`` is not a finite number above 0.
        """
        timeout_s = check_timeout(timeout_s)
        if explicit:
            candidates = [(ENGINE_OPTION, str(explicit))]
        elif os.environ.get(ENGINE_ENV):
            candidates = [(ENGINE_ENV, os.environ[ENGINE_ENV])]
        else:
            candidates = [("PATH", name) for name in ENGINE_NAMES]
        exe = None
        for origin, name in candidates:
            if os.sep in name or (os.altsep and os.altsep in name) or name.startswith("~"):
                exe = _executable(Path(name), origin)
            else:
                exe = _on_path(name, origin)
            if exe is not None:
                break
        if exe is None:
            origin, name = candidates[0]
            where = f"{name!r} from {origin}" if origin != "PATH" else "'liggghts' on PATH"
            raise EngineError(f"LIGGGHTS not found ({where}): {INSTALL_HINT}")
        mpirun = None
        if n_procs > 1 or hostfile is not None:
            found = shutil.which("mpirun")
            if not found:
                raise EngineError("mpirun not found for a parallel run: install it with 'apt-get install openmpi-bin'")
            mpirun = Path(found).resolve()
        if hostfile is not None and not Path(hostfile).is_file():
            raise EngineError(f"hostfile not found: {hostfile}")
        return cls(exe, n_procs, mpirun, Path(hostfile).resolve() if hostfile else None, timeout_s)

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

        A watchdog stops the engine at ``timeout_s`` of wall-clock time whether or not it
        prints anything; Ctrl-C stops it too (SIGINT, then SIGTERM, then SIGKILL to its
        process group); the logs are kept either way.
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
            raise EngineError(f"could not start {argv[0]}: {exc.strerror or exc}") from None
        timed_out = threading.Event()
        watchdog = None
        if self.timeout_s is not None:
            def expire() -> None:
                timed_out.set()
                _stop(proc)

            watchdog = threading.Timer(self.timeout_s, expire)
            watchdog.daemon = True
            watchdog.start()
        try:
            assert proc.stdout is not None
            with terminate_as_interrupt():
                for line in proc.stdout:
                    screen.write(line)
                    if progress.feed(line) and on_progress is not None:
                        on_progress(progress)
                code = proc.wait()
        except KeyboardInterrupt:
            _stop(proc)
            raise EngineError(f"interrupted: the engine was stopped; logs kept in {directory}") from None
        finally:
            if watchdog is not None:
                watchdog.cancel()
            screen.close()
        if timed_out.is_set():
            raise EngineError(f"the engine ran past its {self.timeout_s:g} s timeout and was stopped at "
                              f"t = {progress.sim_time_s:g} s; logs kept in {directory}")
        return code


@contextlib.contextmanager
def terminate_as_interrupt():
    """SIGTERM (a batch system's or ``kill``'s stop) takes the Ctrl-C path while the engine runs.

    The engine runs in a session of its own (so that a stop reaches every MPI rank through
    its process group); left to SIGTERM's default, chute would die and leave that group
    running.  Signal handlers can only be set from the main thread; elsewhere (a worker
    thread of a parallel sweep) the default stays.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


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


def existing_logs(directory: Path) -> list[Path]:
    """The run's logs that exist (the engine may die before it opens its own)."""
    return [directory / name for name in (SCREEN_LOG, ENGINE_LOG) if (directory / name).is_file()]


def _logs_text(directory: Path) -> str:
    logs = existing_logs(directory)
    return f"logs in {', '.join(map(str, logs))}" if logs else f"no engine log was written in {directory}"


def describe_failure(directory: Path, progress: Progress, returncode: int) -> Optional[str]:
    """Why a run failed, in one line, or None when it did not."""
    if progress.errors:
        return progress.errors[0]
    if returncode != 0:
        log_hint = f"; see {directory / SCREEN_LOG}" if (directory / SCREEN_LOG).is_file() else ""
        return f"the engine exited with status {returncode}{log_hint}"
    ts = [w for w in progress.warnings if "time" in w.lower() and "step" in w.lower()]
    if ts:
        return f"time step warning from the engine: {ts[0]}"
    return None


def run_and_record(profile: "EngineProfile", directory: Path, manifest: RunManifest, what: str,
                   on_progress=None) -> RunManifest:
    """Run the manifest's deck in ``directory``, record the outcome in its manifest, fail in one line.

    The manifest gains the argument list, engine, exit code, wall time, insertion counts,
    delivered mass, final particle count, simulated time, the engine's first warnings and
    the status (``ok`` or ``failed`` with the reason); a failed or short run raises
    :class:`EngineError` naming ``what`` and the logs that exist.
    """
    progress = Progress(duration_s=manifest.duration_s)
    write_manifest(directory, manifest.model_copy(update={"status": "running"}))
    t0 = time.monotonic()
    failure: Optional[str] = None
    code: Optional[int] = None
    try:
        code = profile.run(directory, manifest.deck, progress, on_progress)
        why = describe_failure(directory, progress, code)
        if why is not None:
            failure = f"{what} failed: {why} ({_logs_text(directory)})"
        elif progress.sim_time_s < 0.999 * manifest.duration_s - 1e-9:
            failure = (f"{what} stopped at t = {progress.sim_time_s:g} s of {manifest.duration_s:g} s "
                       f"({_logs_text(directory)})")
    except EngineError as exc:
        failure = str(exc)
    manifest = manifest.model_copy(update={
        "status": "ok" if failure is None else "failed",
        "failure": failure,
        "argv": profile.argv(manifest.deck),
        "engine": str(profile.executable),
        "exit_code": code,
        "wall_time_s": time.monotonic() - t0,
        "inserted_count": progress.inserted_count,
        "inserted_kg": progress.inserted_kg,
        "delivered_kg": progress.delivered_kg if "sink[1]" in progress.thermo_header else None,
        "delivered_count": progress.delivered_count if "sink[2]" in progress.thermo_header else None,
        "final_atoms": progress.atoms,
        "sim_time_s": progress.sim_time_s,
        "engine_warnings": progress.warnings[:20],
    })
    write_manifest(directory, manifest)
    if failure is not None:
        raise EngineError(failure)
    return manifest


@contextlib.contextmanager
def run_folder(out: Path, *, overwrite: bool = False) -> Iterator[Path]:
    """The folder a run writes into, swapped in at ``out`` only when the run succeeds.

    The run writes into a sibling temporary folder; ``out`` keeps whatever it held until
    then (a failed ``--overwrite`` leaves the earlier run whole, tables and manifest of
    one run).  A failed run's folder is kept, with its logs, at ``out`` when nothing was
    there, else at ``<out>.failed``; the error says where.

    Raises
    ------
    OutputExistsError
        ``out`` holds files and ``overwrite`` is false.
    """
    with output_folder(out, overwrite=overwrite, on_kept=_manifest_names_kept_folder) as directory:
        yield directory


def _manifest_names_kept_folder(made_in: Path, kept: Path) -> None:
    """A kept failed run's manifest names the folder it is in, not the temporary one it was made in."""
    if not (kept / MANIFEST).is_file():
        return
    manifest = read_manifest(kept)
    if manifest.failure:
        write_manifest(kept, manifest.model_copy(update={"failure": retarget(manifest.failure, made_in, kept)}))
