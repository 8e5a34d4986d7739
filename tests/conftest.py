"""Shared fixtures: the paper's cases, and edited copies of them for bad-input tests."""

from __future__ import annotations

import copy
import os
import shutil
import signal
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "cases"
HOOD_5TPH = CASES / "uow_hood_2mps_5tph.yaml"

# The report's off-screen 3-D views cost seconds of CPU each: compare and diagnose draw them
# in the tests that test them (tests/report/test_browser.py passes --views), not in every other.
os.environ.setdefault("CHUTE_VIEWS", "0")

# A shell without job control starts a background job (`make test &`, `nohup ... &`, a CI
# runner) with SIGINT ignored, and an ignored signal stays ignored across fork and exec: the
# engines and chute processes the Ctrl-C and watchdog tests start would then never see the
# SIGINT those tests are about.  A Python handler is reset to the default on exec, so setting
# Python's own handler here gives every child the default a terminal's Ctrl-C meets.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def paper_case_dict() -> dict:
    return yaml.safe_load(HOOD_5TPH.read_text())


@pytest.fixture
def write_case(tmp_path):
    """Write a case mapping (or text) into a temporary folder that also holds the recordings."""
    shutil.copytree(CASES / "recordings", tmp_path / "recordings")

    def write(data, name: str = "case.yaml") -> Path:
        path = tmp_path / name
        path.write_text(data if isinstance(data, str) else yaml.safe_dump(copy.deepcopy(data), sort_keys=False))
        return path

    return write


def set_key(data: dict, dotted: str, value) -> dict:
    """Return a copy of ``data`` with the dotted key set (``None`` deletes it)."""
    data = copy.deepcopy(data)
    *parents, last = dotted.split(".")
    node = data
    for p in parents:
        node = node[int(p)] if isinstance(node, list) else node[p]
    if value is None:
        del node[last]
    else:
        node[last] = value
    return data
