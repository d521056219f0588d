"""The one display table of the run metrics: (key, header, decimals) per metric.

Every table of the package (``aftdo report``'s metrics table, the multi-seed
benchmark table) takes its headers and decimals from :data:`METRIC_COLUMNS`
through :func:`columns`, so a metric reads the same wherever it is shown.
The keys are those of :func:`aftdo_ros.core.metrics.compute_metrics`; times
marked ``after t_f`` are counted from the fault.
"""
from typing import Sequence, Tuple

#: (metric key, table header, decimals) of every metric a table shows.
METRIC_COLUMNS = (
    ('overshoot_pct', 'overshoot %', 2),
    ('overshoot_m', 'overshoot m', 3),
    ('fault_response_pct', 'fault response %', 2),
    ('estimation_error_pct', 'est. error % (t_f+0.5..5 s)', 2),
    ('estimation_error_transient_pct', 'est. error % (t_f..t_f+2 s)', 1),
    ('estimation_peak_pct', 'est. peak %', 0),
    ('estimation_time_90_s', 'est. 90 % time [s after t_f]', 2),
    ('recovery_time_s', 'recovery 0.05 m [s after t_f]', 2),
    ('recovery_time_0p1_s', 'recovery 0.1 m [s after t_f]', 2),
    ('rms_error_m', 'RMS error m', 4),
    ('max_tilt_deg', 'max tilt deg', 1),
    ('saturation_time_s', 'saturation s', 2),
    ('pre_fault_saturation_s', 'pre-fault saturation s', 2),
    ('command_change_mean', 'command change rad/s/tick', 1),
    ('control_variation_rad_s', 'cmd change rad/s', 1),
    ('steady_error_m', 'steady error m', 3),
    ('loss_of_control_time_s', 'loss of control [s]', 2),
)

_BY_KEY = {key: (key, header, decimals) for key, header, decimals in METRIC_COLUMNS}


def columns(keys: Sequence[str]) -> Tuple[Tuple[str, str, int], ...]:
    """The (key, header, decimals) rows of ``keys``, in that order (KeyError if unknown)."""
    return tuple(_BY_KEY[k] for k in keys)
