"""Line a model's velocity profile up with recorded velocity-by-angle tables.

Only the figures the analytic commands print live here (bias, RMSE and the paper's
headline figure, the exit-velocity error in percent); the full comparison report
builds on the same alignment.
"""

from __future__ import annotations

from chutecli.analysis.comparison import PROFILE_ERROR_KEYS, align_velocity, model_at, velocity_metrics  # noqa: F401
from chutecli.tables import VelocityTable


def profile_errors(zone_flow, table: VelocityTable, method=None) -> dict:
    """Bias, RMSE and exit error of a modelled zone against a recorded table.

    ``method`` (the recording's :data:`~chutecli.spec.model.RecordingMethod`) reads the
    modelled speeds as the recording was taken (:mod:`chutecli.analysis.observe`: a
    tracked reading's mean is |v + e|, 0.1-0.2 % above v at 2-3 m/s); None: the model's own.

    The recorded "exit" is the last recorded bin in flow order (towards decreasing θ on
    the hood, increasing θ on the spoon), as the paper's exit velocity is Table 2's 0 deg row.
    The figures come from :mod:`chutecli.analysis.comparison` (the comparison report's code).
    """
    theta, v = zone_flow.theta_deg, zone_flow.v_mps
    if method is not None and method.kind != "grid_envelope":
        from chutecli.analysis.observe import observe_speed_stream

        theta, v = observe_speed_stream(method, table.zone, theta, v).profile("speed")
    metrics = velocity_metrics(align_velocity(theta, v, table), table.zone)
    return {k: metrics[k] for k in PROFILE_ERROR_KEYS if k in metrics}


def exit_errors(flow_result, recordings) -> list[dict]:
    """Errors of every modelled zone against every binned recording of that zone."""
    out = []
    zones = {z.zone: z for z in flow_result.zones}
    for rec in recordings:
        if not isinstance(rec.data, VelocityTable) or rec.zone not in zones:
            continue
        out.append({"zone": rec.zone, "label": rec.label, "file": str(rec.path), **profile_errors(zones[rec.zone], rec.data, getattr(rec, "method", None))})
    return out
