"""Launch states of the chute-flow model: the per-layer discharge test, with adhesion."""

from __future__ import annotations

import pytest


def test_stream_launches_are_cema_6_without_adhesion_and_wrap_further_with_it():
    from chutecli.physics.trajectory_methods import launch_summary
    from chutecli.predict.trajectory import operating_point, stream_launches
    from chutecli.spec.loader import load_case
    from chutecli.spec.overrides import with_overrides
    from tests.conftest import CASES

    case = load_case(CASES / "uow_trajectory_1mps.yaml")
    summary = launch_summary("cema_6", operating_point(case))
    for stream, (x0, z0, vx0, vz0) in stream_launches(case).items():
        assert x0 == pytest.approx(float(summary[stream]["x0_m"]), abs=1e-12)
        assert z0 == pytest.approx(float(summary[stream]["z0_m"]), abs=1e-12)
    # at 1 m/s the burden wraps the pulley; adhesion holds it on longer (later release)
    sticky = with_overrides(case, {"material.adhesive_stress_pa": 10.0})
    assert stream_launches(sticky)["centroid"][0] > stream_launches(case)["centroid"][0]
