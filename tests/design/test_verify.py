"""The pure parts of ``chute design --verify-dem``: which points run, at which coarse-graining.

The DEM run itself is shown by the smoke brief cases/design/uow_rig_verify_smoke.yaml
(docs/design.md records the run); at several minutes under load it is not a test.
"""

from __future__ import annotations

from chutecli.design.layout import OperatingPoint, case_at, operating_points
from chutecli.design.verify import coarse_graining_factor, corners
from chutecli.spec.loader import load_case
from tests.conftest import CASES


def test_corners_are_the_extremes_of_both_axes():
    points = [OperatingPoint(v, q, 2.0) for v in (2.0, 2.5, 3.0) for q in (5.0, 10.0, 28.0)]
    got = {(p.belt_speed_mps, p.feed_rate_tph) for p in corners(points)}
    assert got == {(2.0, 5.0), (2.0, 28.0), (3.0, 5.0), (3.0, 28.0)}


def test_coarse_graining_follows_the_validated_cases():
    """docs/coarse-graining.md: at 2 m/s, 5 t/h k = 1.5 held and k = 2 did not; at 28 t/h k = 2 held."""
    brief = load_case(CASES / "design" / "uow_rig.yaml")
    k = {(p.belt_speed_mps, p.feed_rate_tph): coarse_graining_factor(case_at(brief, p)) for p in operating_points(brief)}
    assert k[(2.0, 5.0)] == 1.5
    assert k[(2.0, 28.0)] == 2.0
