"""Read LIGGGHTS ``dump custom`` files, text or binary, driven by column names.

A dump file holds one or more frames::

    ITEM: TIMESTEP
    8000
    ITEM: NUMBER OF ATOMS
    6024
    ITEM: BOX BOUNDS ff ff ff
    -0.66 1.45
    ...
    ITEM: ATOMS id type x y z vx vy vz radius mass
    1 1 0.1 ...

Columns are looked up by name from the ``ITEM: ATOMS`` line, never by position, so a
deck that dumps more or other columns still parses.  The numeric block of a frame is
converted in one call to pandas' C parser, which keeps parsing far from being the
bottleneck of an analysis (``make bench`` measures it).

**Binary dumps.** LIGGGHTS writes a dump whose file name ends in ``.bin`` in binary
(``src/dump.cpp``: the suffix sets ``binary``; ``DumpCustom::header_binary`` and
``write_binary``), one record per frame, native byte order::

    int64 timestep, int64 n_atoms, int32 triclinic, int32 boundary[3][2],
    float64 xlo, xhi, ylo, yhi, zlo, zhi  (triclinic: + xy, xz, yz),
    int32 size_one (columns), int32 n_chunks,
    n_chunks x (int32 n_values, float64 values[n_values])   # one chunk per writing process

The column names are not in the file: chute writes them next to the dumps
(``columns.txt``, one line, the names of the deck's ``dump custom``).  A binary frame is
read with ``np.frombuffer`` (no parsing), at the speed of reading its bytes.
"""

from __future__ import annotations

import io
import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from chutecli.errors import RunError

_FRAME = re.compile(rb"ITEM: TIMESTEP\s*\n")
_DIGITS = re.compile(r"\d+")
_DUMP_NAME = re.compile(r"^particles_(\d+)\.(dump|bin)$")
#: File holding the column names of binary dumps, in the dump folder.
COLUMNS_FILE = "columns.txt"
#: A binary frame's fixed head: the header, then the column count and the number of chunks.
_BIN_FRAME_HEAD = np.dtype([("timestep", "<i8"), ("n_atoms", "<i8"), ("triclinic", "<i4"), ("boundary", "<i4", (6,)),
                            ("box", "<f8", (6,)), ("size_one", "<i4"), ("n_chunks", "<i4")])
_BIN_FRAME_HEAD_TRICLINIC = np.dtype([("timestep", "<i8"), ("n_atoms", "<i8"), ("triclinic", "<i4"),
                                      ("boundary", "<i4", (6,)), ("box", "<f8", (9,)), ("size_one", "<i4"),
                                      ("n_chunks", "<i4")])


class DumpError(RunError, ValueError):
    """A dump file that does not follow the ``dump custom`` layout (file and line in the message)."""


@dataclass(frozen=True)
class DumpFrame:
    """One frame of a dump: atoms' columns by name."""

    timestep: int
    box_lo: tuple[float, float, float]
    box_hi: tuple[float, float, float]
    columns: dict[str, np.ndarray]
    source: str = ""
    #: Line of the frame's ``ITEM: ATOMS`` header in ``source`` (1-based; None if unknown).
    header_line: int | None = None

    @property
    def n_atoms(self) -> int:
        first = next(iter(self.columns.values()), None)
        return 0 if first is None else int(first.size)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise DumpError(self.source, f"dump has no column {name!r} (columns: {', '.join(self.columns)})",
                            self.header_line) from None


def _parse_block(body: bytes, n_rows: int, n_cols: int) -> np.ndarray | None:
    """The numeric block as an (n_rows, n_cols) array, or None if it is not one.

    LIGGGHTS writes single spaces with a trailing one; pandas' C parser reads that
    layout about three times faster than ``np.fromstring`` (see ``make bench``).  Any
    other whitespace falls back to numpy's whitespace-agnostic parser.
    """
    import pandas as pd  # here: a run that only writes binary dumps never needs it

    try:
        frame = pd.read_csv(io.BytesIO(body), sep=" ", header=None, usecols=range(n_cols), dtype=np.float64,
                            engine="c", na_filter=True)
        values = frame.to_numpy()
        if values.shape == (n_rows, n_cols) and not np.isnan(values).any():
            return values
    except (ValueError, pd.errors.ParserError):
        pass
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            flat = np.fromstring(body, dtype=float, sep=" ")
        except ValueError:  # bytes that are no numbers at all
            return None
    if flat.size != n_rows * n_cols:
        return None
    return flat.reshape(n_rows, n_cols)


def _bad_row(body: bytes, n_rows: int, n_cols: int, first_line: int) -> tuple[int, str]:
    """Where and why a numeric block is not ``n_rows`` rows of ``n_cols`` numbers (the slow path,
    taken only for a damaged frame)."""
    rows = body.split(b"\n")
    while rows and not rows[-1].strip():
        rows.pop()
    for i, row in enumerate(rows):
        fields = row.split()
        if len(fields) != n_cols:
            cut = " (the file ends mid-line)" if i == len(rows) - 1 else ""
            return first_line + i, f"expected {n_cols} numbers, found {len(fields)}{cut}"
        try:
            values = [float(f) for f in fields]
        except ValueError:
            return first_line + i, f"expected {n_cols} numbers, found {row[:60].decode(errors='replace')!r}"
        if not all(math.isfinite(v) for v in values):
            return first_line + i, "a value is not finite (nan or inf)"
    return first_line, f"the frame holds {len(rows)} atom rows, its header says {n_rows} (ITEM: NUMBER OF ATOMS)"


def _parse_frame(chunk: bytes, source: str, line: int) -> DumpFrame:
    """One frame; ``line`` is the line of its ``ITEM: TIMESTEP`` in ``source``."""
    lines = chunk.split(b"\n", 9)

    def field(i: int, what: str, convert):
        try:
            return convert(lines[i])
        except (IndexError, ValueError, UnicodeDecodeError):
            got = lines[i][:60].decode(errors="replace") if i < len(lines) else "the end of the file"
            raise DumpError(source, f"expected {what}, found {got!r}", line + 1 + i) from None

    def item(i: int, name: bytes) -> None:
        if i >= len(lines) or not lines[i].startswith(name):
            got = lines[i][:60].decode(errors="replace") if i < len(lines) else "the end of the file"
            raise DumpError(source, f"expected {name.decode()!r}, found {got!r}", line + 1 + i)

    timestep = field(0, "the time step (an integer >= 0)", lambda b: _non_negative(int(b)))
    item(1, b"ITEM: NUMBER OF ATOMS")
    n = field(2, "the number of atoms (an integer >= 0)", lambda b: _non_negative(int(b)))
    item(3, b"ITEM: BOX BOUNDS")
    bounds = [field(4 + i, "two finite box bounds, low <= high", _bounds) for i in range(3)]
    item(7, b"ITEM: ATOMS")
    header_line = line + 8
    names = field(7, "column names after 'ITEM: ATOMS'", lambda b: b.decode("ascii").split()[2:])
    if not names:
        raise DumpError(source, "expected column names after 'ITEM: ATOMS'", header_line)
    if len(set(names)) != len(names):
        raise DumpError(source, f"repeated column names in {names}", header_line)
    body = lines[8] + (b"\n" + lines[9] if len(lines) > 9 else b"") if len(lines) > 8 else b""
    if n == 0:
        if body.strip():
            raise DumpError(source, "the header says 0 atoms but atom rows follow", header_line + 1)
        values = np.empty((0, len(names)))
    else:
        values = _parse_block(body, n, len(names))
        if values is None or not np.isfinite(values).all():
            bad_line, why = _bad_row(body, n, len(names), header_line + 1)
            raise DumpError(source, f"frame at step {timestep} does not hold {n} rows of {len(names)} numbers: {why}",
                            bad_line)
    cols = {name: np.ascontiguousarray(values[:, i]) for i, name in enumerate(names)}
    return DumpFrame(
        timestep,
        (bounds[0][0], bounds[1][0], bounds[2][0]),
        (bounds[0][1], bounds[1][1], bounds[2][1]),
        cols,
        source,
        header_line,
    )


def _non_negative(value: int) -> int:
    if value < 0:
        raise ValueError(value)
    return value


def _bounds(text: bytes) -> tuple[float, float]:
    lo, hi = (float(v) for v in text.split()[:2])
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ValueError(text)
    return lo, hi


def dump_columns(directory: str | Path) -> list[str]:
    """Column names of the binary dumps in ``directory`` (from its ``columns.txt``)."""
    path = Path(directory) / COLUMNS_FILE
    try:
        names = path.read_text().split()
    except (OSError, UnicodeDecodeError) as exc:
        raise DumpError(path, f"binary dumps need their column names in this file ({getattr(exc, 'strerror', None) or exc})") from None
    if not names or len(set(names)) != len(names):
        raise DumpError(path, f"expected one line of distinct column names, got {names}", 1)
    return names


def _read_file(path: Path) -> np.ndarray:
    """The bytes of a file, read into one array (no file stays open: a memory map would hold a
    descriptor per frame a caller keeps)."""
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as exc:
        raise DumpError(path, f"cannot read the dump ({exc.strerror or exc})") from None
    if not data.size:
        raise DumpError(path, "not a LIGGGHTS dump (the file is empty)")
    return data


def iter_binary_frames(path: str | Path, columns: list[str] | None = None) -> Iterator[DumpFrame]:
    """Every frame of one binary dump file (``.bin``), in file order.

    ``columns`` defaults to the names in the file's folder (:func:`dump_columns`).  The file
    is read in one call and each frame's values are one ``np.frombuffer`` view (one per chunk,
    i.e. per writing process, joined only when there are several): no per-atom Python and,
    for a single chunk, no copy.  The columns are strided views of the frame's table.

    Raises
    ------
    DumpError
        The file cannot be read, is truncated, or its frames do not match the column names.
    """
    path = Path(path)
    names = columns if columns is not None else dump_columns(path.parent)
    data = _read_file(path)
    source = str(path)
    pos, end = 0, data.size
    while pos < end:
        try:
            triclinic = int(np.frombuffer(data, "<i4", 1, pos + 16)[0])
            head_type = _BIN_FRAME_HEAD_TRICLINIC if triclinic else _BIN_FRAME_HEAD
            timestep, n, _, _, box, size_one, n_chunks = np.frombuffer(data, head_type, 1, pos)[0].item()
            pos += head_type.itemsize
            if size_one != len(names):
                raise DumpError(path, f"frame at step {timestep} has {size_one} columns, "
                                      f"{len(names)} named in {COLUMNS_FILE} ({' '.join(names)})")
            if n_chunks < 0 or n < 0:
                raise ValueError("negative counts")
            parts = []
            for _ in range(n_chunks):
                n_values = int(np.frombuffer(data, "<i4", 1, pos)[0])
                parts.append(np.frombuffer(data, "<f8", n_values, pos + 4))
                pos += 4 + 8 * n_values
        except ValueError as exc:  # frombuffer past the end (or a negative count): a truncated file
            raise DumpError(path, f"truncated or damaged binary dump at byte {pos} ({exc})") from None
        values = parts[0] if len(parts) == 1 else np.concatenate(parts) if parts else np.empty(0)
        if values.size != n * size_one:
            raise DumpError(path, f"frame at step {timestep} holds {values.size} values, "
                                  f"expected {n} atoms x {size_one} columns")
        # as the text reader: a nan or inf (a damaged file, a diverged run) refused, not reduced
        if not (np.isfinite(values).all() and np.isfinite(box).all()):
            raise DumpError(path, f"frame at step {timestep}: a value or box bound is not finite (nan or inf)")
        table = values.reshape(n, size_one)
        xlo, xhi, ylo, yhi, zlo, zhi = box.tolist()[:6]
        # columns are strided views of the frame (no copy): the reduction only indexes them
        yield DumpFrame(timestep, (xlo, ylo, zlo), (xhi, yhi, zhi),
                        {name: table[:, i] for i, name in enumerate(names)}, source)


def iter_frames(path: str | Path, columns: list[str] | None = None) -> Iterator[DumpFrame]:
    """Every frame of one dump file (text, or binary for a ``.bin`` name), in file order.

    Raises
    ------
    DumpError
        The file cannot be read, or is not a ``dump custom`` file; the message
        names the file and the line.
    """
    path = Path(path)
    if path.suffix == ".bin":
        yield from iter_binary_frames(path, columns)
        return
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DumpError(path, f"cannot read the dump ({exc.strerror or exc})") from None
    matches = list(_FRAME.finditer(data))
    if not matches:
        what = "the file is empty" if not data.strip() else "no 'ITEM: TIMESTEP'"
        raise DumpError(path, f"not a LIGGGHTS dump ({what})", 1)
    if data[: matches[0].start()].strip():
        raise DumpError(path, "expected 'ITEM: TIMESTEP' at the start of the dump", 1)
    line, counted = 1, 0
    for m, following in zip(matches, matches[1:] + [None]):
        line += data.count(b"\n", counted, m.start())
        counted = m.start()
        end = following.start() if following is not None else len(data)
        yield _parse_frame(data[m.end():end].rstrip(b"\n"), str(path), line)


def read_dump(path: str | Path) -> list[DumpFrame]:
    return list(iter_frames(path))


def dump_step(path: str | Path) -> int:
    """Time step in a dump file's name (``particles_<step>.dump``), -1 if none."""
    digits = _DIGITS.findall(path.stem if isinstance(path, Path) else Path(path).stem)
    return int(digits[-1]) if digits else -1


def dump_files(directory: str | Path, pattern: str | None = None) -> list[Path]:
    """Dump files of a run in time-step order: ``particles_<step>.bin`` (binary), else
    ``particles_<step>.dump`` (text), or what ``pattern`` matches.

    Files the pattern does not match are not the run's and are left alone; a name the
    pattern matches must be ``particles_<step>.dump``, a regular file, with a step no
    other file has.

    Raises
    ------
    DumpError
        The folder is missing or not a folder, or a matched name breaks the rule above.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise DumpError(directory, "dump folder not found (a run writes its dumps into dumps/)")
    default = pattern is None
    if default:
        pattern = "particles_*.bin" if any(directory.glob("particles_*.bin")) else "particles_*.dump"
    files = sorted(directory.glob(pattern), key=lambda p: (dump_step(p), p.name))
    steps: dict[int, Path] = {}
    for path in files:
        if default and not _DUMP_NAME.match(path.name):
            raise DumpError(path, "stray file in the dump folder: expected the name particles_<step>.bin or .dump")
        if not path.is_file():
            raise DumpError(path, "expected a dump file, found a folder or special file")
        step = dump_step(path)
        if step in steps:
            raise DumpError(path, f"two dump files for step {step} ({steps[step].name} and {path.name})")
        steps[step] = path
    return files


def read_series(directory: str | Path, pattern: str | None = None) -> Iterator[DumpFrame]:
    """Every frame of a run's dump series, in time order.

    Raises
    ------
    DumpError
        A file is damaged (see :func:`iter_frames`), its name's step is not its first
        frame's, or the series' time steps do not increase.
    """
    last = -1
    files = dump_files(directory, pattern)
    # the column names of binary dumps once for the series, not once per file
    columns = dump_columns(directory) if any(p.suffix == ".bin" for p in files) else None
    for path in files:
        named_step = dump_step(path)
        for i, frame in enumerate(iter_frames(path, columns if path.suffix == ".bin" else None)):
            if i == 0 and frame.timestep != named_step:
                raise DumpError(path, f"the file name says step {named_step}, its first frame is step "
                                      f"{frame.timestep} (renamed or mixed-up dump)", 2)
            if frame.timestep <= last:
                raise DumpError(path, f"time step {frame.timestep} does not follow step {last} of the series",
                                (frame.header_line or 9) - 7)
            last = frame.timestep
            yield frame
