"""Property tests of the dump reader: a damaged dump is read or refused with one
:class:`DumpError` line naming the file, never another exception, and what it reads is whole.

The dumps damaged are one frame (650 atoms) recorded from a real LIGGGHTS run, in text
and in binary (tests/data/smoke_run_bin/README.md): cut anywhere, bytes overwritten,
a span deleted, a piece of dump syntax (a line break, a frame header, ``nan``, ``1e999``)
inserted, or a value made nan or infinite, one to three times.  Seeds are fixed (``derandomize=True``); ``make test`` runs
300 examples per format, ``make slow`` ten times as many.  docs/hardening.md lists it.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from chutecli.dem.dumps import DumpError, dump_columns, iter_frames
from tests.conftest import ROOT

RECORDED = ROOT / "tests" / "data" / "smoke_run_bin"
COLUMNS = dump_columns(RECORDED)
ORIGINAL = {suffix: (RECORDED / f"particles_4000{suffix}").read_bytes() for suffix in (".dump", ".bin")}
#: Where the binary frame's values begin: its head (step, atoms, triclinic flag, 6 boundary
#: flags, 6 box bounds, columns, chunks: 100 bytes) and the one chunk's value count (4 bytes).
BIN_VALUES_AT = 104
SPECIAL_DOUBLES = tuple(struct.pack("<d", v) for v in (float("nan"), float("inf"), float("-inf")))
SYNTAX = (b"\n", b" ", b"ITEM: TIMESTEP\n", b"ITEM: NUMBER OF ATOMS\n", b"ITEM: ATOMS id x\n", b"nan", b"-inf",
          b"1e999", b"-", b"\x00", b"\xff\xfe", b"ITEM: BOX BOUNDS ff ff ff\n1 0\n")


@st.composite
def damaged(draw, suffix: str) -> bytes:
    data = bytearray(ORIGINAL[suffix])
    for _ in range(draw(st.integers(1, 3))):
        at = draw(st.integers(0, len(data)))
        action = draw(st.sampled_from(["cut", "overwrite", "delete", "insert", "special value"]))
        if action == "special value":  # nan or inf in a value's place (binary) / a number's place (text)
            if suffix == ".bin":
                at = BIN_VALUES_AT + 8 * draw(st.integers(0, (len(ORIGINAL[suffix]) - BIN_VALUES_AT) // 8 - 1))
                data[at:at + 8] = draw(st.sampled_from(SPECIAL_DOUBLES))
            else:
                data[at:at] = draw(st.sampled_from([b"nan", b"inf", b"-inf", b"1e999"]))
        elif action == "cut":
            del data[at:]
        elif action == "overwrite":
            piece = draw(st.binary(min_size=1, max_size=8))
            data[at:at + len(piece)] = piece
        elif action == "delete":
            del data[at:at + draw(st.integers(1, 400))]
        else:
            data[at:at] = draw(st.sampled_from(SYNTAX) | st.binary(min_size=1, max_size=8))
    return bytes(data)


def read_or_refuse(tmp_path_factory, suffix: str, data: bytes) -> None:
    path = tmp_path_factory.mktemp("d") / f"particles_4000{suffix}"
    path.write_bytes(data)
    try:
        frames = list(iter_frames(path, COLUMNS if suffix == ".bin" else None))
    except DumpError as err:
        message = str(err)
        assert message.startswith(str(path)) and "\n" not in message and "\r" not in message, message
        return
    for frame in frames:  # what is read is whole: every column has one finite value per atom
        sizes = {name: values.size for name, values in frame.columns.items()}
        assert set(sizes.values()) <= {frame.n_atoms}, sizes
        assert all(np.isfinite(values).all() for values in frame.columns.values())
        assert all(np.isfinite(frame.box_lo)) and all(np.isfinite(frame.box_hi))


FAST = settings(derandomize=True, max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(FAST, max_examples=3000)


def _examples(tmp_path_factory, suffix: str, how: settings) -> None:
    @how
    @given(damaged(suffix))
    def check(data):
        read_or_refuse(tmp_path_factory, suffix, data)

    check()


@pytest.mark.parametrize("suffix", [".dump", ".bin"])
def test_a_damaged_dump_is_read_whole_or_refused_in_one_line(tmp_path_factory, suffix):
    _examples(tmp_path_factory, suffix, FAST)


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".dump", ".bin"])
def test_a_damaged_dump_is_read_whole_or_refused_in_one_line_long(tmp_path_factory, suffix):
    _examples(tmp_path_factory, suffix, SLOW)
