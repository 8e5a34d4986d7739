"""Writing outputs: atomic files and folders, JSON and CSV, all with the user's umask.

Every output of chute is written through here, so that

* a file is written to a temporary name beside it and moved into place (a reader never
  sees half a file, a failure leaves the old one);
* a file gets the permissions the user's umask gives (``tempfile.mkstemp`` alone makes
  every file 0600);
* JSON is strict (NaN and infinities become null, numpy scalars plain numbers) and
  carries the chute version;
* a command's output folder follows one rule (:func:`output_folder`): refused when it
  holds results unless ``--overwrite``, an empty or impossible path refused in one
  line, written beside the old folder and swapped in only when the command succeeds.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterator, Optional

import numpy as np

if TYPE_CHECKING:  # pandas costs a DEM run's start 0.4 s of CPU; only CSV writers need it
    import pandas as pd

from chutecli import __version__
from chutecli.errors import EngineError, OptionError, OutputExistsError

#: Float format of every CSV table: six significant digits (the dumps' own precision).
CSV_FLOAT_FORMAT = "%.6g"


def _read_umask() -> int:
    """The process umask, read without changing it (Linux), else by setting and restoring it."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """Mode of a new regular file under the current umask (as ``open(..., 'w')`` gives)."""
    return 0o666 & ~_read_umask()


def folder_mode() -> int:
    return 0o777 & ~_read_umask()


def json_safe(value):
    """A value made JSON-safe: NaN and infinities become null, numpy scalars and arrays plain values,
    paths text."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, Path):
        return str(value)
    return value


def atomic_write(path: Path, write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then move it over ``path``.

    The file ends with the mode the umask gives; on failure the temporary file is removed
    and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def write_text(path: Path, text: str) -> Path:
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def write_json(path: Path, data: dict, *, stamp: bool = True) -> Path:
    """``data`` as indented strict JSON; ``stamp`` puts ``chute_version`` first."""
    payload = {"chute_version": __version__, **json_safe(data)} if stamp else json_safe(data)
    return write_text(path, json.dumps(payload, indent=2, allow_nan=False) + "\n")


def write_csv(path: Path, frame: pd.DataFrame) -> Path:
    return atomic_write(path, lambda p: frame.to_csv(p, index=False, float_format=CSV_FLOAT_FORMAT))


# ---------------------------------------------------------------------------- output folders
def holds_results(folder: Path) -> bool:
    return folder.is_dir() and any(folder.iterdir())


def check_output_folder(out: Path, *, overwrite: bool, option: str = "--out") -> Path:
    """The one output-folder rule, checked before anything is computed.

    Raises
    ------
    OptionError
        ``out`` is empty text, is a file, or lies where no folder can be made or written.
    OutputExistsError
        ``out`` holds files and ``overwrite`` is false.
    """
    if str(out).strip() in ("", "."):
        raise OptionError(option, "expected a folder for the outputs, got an empty path (or '.')")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OptionError(option, f"{out} is a file, not a folder")
    if holds_results(out) and not overwrite:
        raise OutputExistsError(f"{out} already holds files; choose a new {option} or pass --overwrite")
    parent = _existing_parent(out)
    if not parent.is_dir():
        raise OptionError(option, f"cannot make {out}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OptionError(option, f"cannot write {out}: no permission to write in {parent}")
    return out


def _existing_parent(path: Path) -> Path:
    parent = path.absolute().parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    return parent


def _sibling(out: Path, tag: str) -> Path:
    out.absolute().parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f".{out.name}.{tag}-", dir=out.absolute().parent))


def _link_or_copy(src, dst) -> None:
    try:
        os.link(src, dst)
    except OSError:  # a file system without hard links
        shutil.copy2(src, dst)


def failed_folder(out: Path) -> Path:
    """Where a failed run's folder is kept when ``out`` holds an earlier result: ``<out>.failed``."""
    return out.with_name(out.name + ".failed")


def swap_in(new: Path, out: Path) -> None:
    """Put the finished folder ``new`` at ``out``, replacing what was there."""
    os.chmod(new, folder_mode())
    if out.exists():
        old = _sibling(out, "old")
        os.rmdir(old)
        os.replace(out, old)
        os.replace(new, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(new, out)


def keep_failed(new: Path, out: Path) -> Path:
    """Keep a failed run's folder: at ``out`` when nothing was there, else at ``<out>.failed``."""
    os.chmod(new, folder_mode())
    target = out if not out.exists() else failed_folder(out)
    if target.exists():
        shutil.rmtree(target)
    os.replace(new, target)
    return target


@contextlib.contextmanager
def output_folder(out: Path, *, overwrite: bool, option: str = "--out", keep_on_engine_failure: bool = True,
                  seed_from_existing: tuple[str, ...] = (), seed_by_link: bool = False,
                  on_kept: Optional[Callable[[Path, Path], None]] = None) -> Iterator[Path]:
    """Write a command's outputs into a sibling of ``out`` and swap it in only on success.

    Yields the folder to write into.  When the body raises, ``out`` is untouched; an
    :class:`EngineError` (a run that failed) keeps what was written, with its logs, at
    ``out`` (nothing was there) or ``<out>.failed`` and says where in the error; any
    other error removes it.  ``seed_from_existing`` names entries of an existing ``out``
    copied into the new folder first (a command that reuses earlier runs); with
    ``seed_by_link`` files are hard-linked instead (large dumps are not copied; safe
    because every writer here replaces a file rather than writing into it);
    ``on_kept(temporary, kept)`` mends what a kept folder says about where it was made.

    Raises
    ------
    OptionError, OutputExistsError
        See :func:`check_output_folder`.
    """
    out = check_output_folder(out, overwrite=overwrite, option=option)
    try:
        new = _sibling(out, "new")
    except OSError as exc:
        raise OptionError(option, f"cannot write {out}: {exc.strerror or exc}") from None
    try:
        for name in seed_from_existing:
            src = out / name
            copy = _link_or_copy if seed_by_link else shutil.copy2
            if src.is_dir():
                shutil.copytree(src, new / name, symlinks=True, copy_function=copy)
            elif src.is_file():
                copy(src, new / name)
        yield new
    except EngineError as exc:
        if keep_on_engine_failure and holds_results(new):
            kept = keep_failed(new, out)
            if on_kept is not None:
                on_kept(new, kept)
            text = retarget(str(exc), new, kept)
            if str(kept) not in text:
                text += f"; the failed run is kept in {kept}"
            raise EngineError(text + (f" ({out} still holds the earlier result)" if kept != out else "")) from None
        shutil.rmtree(new, ignore_errors=True)
        raise
    except BaseException:
        shutil.rmtree(new, ignore_errors=True)
        raise
    swap_in(new, out)


def retarget(text: str, new: Path, kept: Path) -> str:
    """An error message that named the temporary folder, naming where it was kept instead."""
    return text.replace(str(new.absolute()), str(kept)).replace(str(new), str(kept))


def temp_log_path(prefix: str = "chute-internal-error-") -> Path:
    fd, path = tempfile.mkstemp(prefix=prefix, suffix=".log")
    os.close(fd)
    return Path(path)
