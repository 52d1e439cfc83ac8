"""The metric catalogue: every metric's name, unit and definition, and nothing else.

Bounds in sweep specs and objectives name metrics from here; the computation is
:mod:`pumactl.analysis.metrics`, and ``docs/metrics.md`` is generated from this table.
"""

from __future__ import annotations

DEFINITIONS: dict[str, tuple[str, str]] = {
    "ss_error": ("rad", "mean of e over the last 10 % of the horizon"),
    "ss_error_final": ("rad", "e at the last sample"),
    "rms_error": ("rad", "sqrt(mean(e^2)) over the whole horizon"),
    "ss_rms_error": ("rad", "sqrt(mean(e^2)) over the last 10 % of the horizon"),
    "iae": ("rad s", "integral of |e| dt"),
    "ise": ("rad^2 s", "integral of e^2 dt"),
    "itae": ("rad s^2", "integral of t |e| dt"),
    "overshoot": ("%", "max excursion of q past the final value, in the step's direction, "
                       "as a percentage of |final - start|; 0 if none"),
    "rise_time": ("s", "time from first reaching 10 % to first reaching 90 % of the step"),
    "settling_time": ("s", "time after the step's start t0 from which |q - final| stays "
                           "within settling_band x |final - start|"),
    "control_effort": ("N^2 m^2 s", "integral of tau^2 dt (controller torque)"),
    "peak_torque": ("N m", "max |tau| over the run (the torque applied, as for "
                           "control_effort)"),
    "tv_rate": ("N m/s", "total variation of tau per second, sum |tau_k+1 - tau_k| / "
                         "duration, for t >= transient"),
    "hf_torque_rms": ("N m", "RMS of the part of tau above the cutoff frequency, from the "
                             "FFT of tau (mean removed, Hann window, power-normalised), "
                             "for t >= transient"),
    "s_sign_change_rate": ("1/s", "sign changes of s per second, for t >= transient; values "
                                  "with |s| <= s_deadband count as zero and are skipped"),
}
OVERALL = {"rms_error": ("rad", "sqrt(mean(e^2)) over the whole horizon and all 3 joints")}


def known_metrics() -> tuple[str, ...]:
    """Names a bound may use: the overall RMS, then the per-joint metrics."""
    return (*OVERALL, *(k for k in DEFINITIONS if k not in OVERALL))
