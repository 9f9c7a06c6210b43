"""Performance measures of a move, as the paper defines them (Section V, Tables II and III), for any signal.

Pure functions on arrays. Signals are sampled at times ``t`` (K,) [s] along
the last-but-one or last axis as documented; leading axes are runs.

* **Settling time** (Table II, Figs. 13-14): time from the end of the motion
  profile until the error enters a band and stays in it (the paper: 70 ms, +-10 um).
* **End-point accuracy** (Table II): the steady-state error, here the largest
  ``|error|`` over a final window after the move.
* **Peak force, peak mechanical power** (Table III).

The paper's Table II/III metrics of a run (G through eq. (1), the moving mass) are
:func:`~ppm_pin.paper.control.metrics.experiment_metrics`.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError

__all__ = [
    "DEFAULT_ACCURACY_WINDOW",
    "end_point_accuracy",
    "peak_force",
    "peak_power",
    "settling_time",
]

DEFAULT_ACCURACY_WINDOW = 20e-3
"""Length [s] of the final window over which the steady-state (end-point) error is taken."""


def _check_time(t, signal, name="error"):
    t = np.asarray(t, dtype=float)
    signal = np.asarray(signal, dtype=float)
    if t.ndim != 1 or signal.shape[-1] != t.shape[0]:
        raise ParameterError(f"{name} must have the time axis last, matching t {t.shape}; got {signal.shape}")
    if t.shape[0] < 2 or np.any(np.diff(t) <= 0.0):
        raise ParameterError("t must hold at least two strictly increasing times [s]")
    return t, signal


def settling_time(t, error, t_start: float, band: float):
    """Time [s] after ``t_start`` from which ``|error| <= band`` holds to the end of the record.

    Args:
        t: Sample times (K,) [s].
        error: Error signal(s) [m], time on the last axis (..., K).
        t_start: Start of the settling interval [s] (end of the motion profile; the paper's: 70 ms).
        band: Half-width of the accuracy band, in the error's unit (the paper's: 10 um).

    Returns:
        Settling time(s) [s], shape ``error.shape[:-1]``: 0 when the error is
        inside the band at ``t_start`` and stays there; ``inf`` when it is
        outside at the last sample (not settled within the record). The
        entry into the band is located by linear interpolation between the
        last sample outside and the first sample inside it.
    """
    t, error = _check_time(t, error)
    if not (band > 0.0 and math.isfinite(band)):
        raise ParameterError(f"band must be a finite number > 0 m, got {band!r}")
    if not t[0] <= t_start < t[-1]:
        raise ParameterError(
            f"t_start = {t_start!r} s must lie in the record [{float(t[0])!r}, {float(t[-1])!r}) s"
        )
    i0 = int(np.searchsorted(t, t_start, side="left"))
    ts = np.concatenate([[t_start], t[i0:]]) if t[i0] > t_start else t[i0:]
    e = np.abs(error[..., i0:])
    if t[i0] > t_start:  # value at t_start by interpolation
        w = (t_start - t[i0 - 1]) / (t[i0] - t[i0 - 1])
        e0 = np.abs((1 - w) * error[..., i0 - 1] + w * error[..., i0])
        e = np.concatenate([e0[..., None], e], axis=-1)
    outside = e > band
    flat_out = outside.reshape(-1, outside.shape[-1])
    flat_e = e.reshape(-1, e.shape[-1])
    result = np.empty(flat_out.shape[0])
    for n, (out, mag) in enumerate(zip(flat_out, flat_e)):
        if not out.any():
            result[n] = 0.0
        elif out[-1]:
            result[n] = math.inf
        else:
            j = int(np.flatnonzero(out)[-1])  # last sample outside; j + 1 is inside
            frac = (mag[j] - band) / (mag[j] - mag[j + 1])
            result[n] = ts[j] + frac * (ts[j + 1] - ts[j]) - t_start
    return result.reshape(outside.shape[:-1]) if outside.ndim > 1 else float(result[0])


def end_point_accuracy(t, error, window: float = DEFAULT_ACCURACY_WINDOW):
    """Steady-state error [m]: ``max |error|`` over the last ``window`` seconds of the record.

    Args:
        t: Sample times (K,) [s].
        error: Error signal(s) [m], time on the last axis (..., K).
        window: Length of the final window [s] (> 0, within the record).
    """
    t, error = _check_time(t, error)
    if not (0.0 < window <= t[-1] - t[0]):
        raise ParameterError(f"window must lie in (0, {t[-1] - t[0]!r}] s, got {window!r}")
    mask = t >= t[-1] - window - 1e-12
    out = np.max(np.abs(error[..., mask]), axis=-1)
    return float(out) if np.ndim(out) == 0 else out


def peak_force(tau) -> np.ndarray:
    """``max |tau_i|`` over time per coordinate [N or N m]; ``tau`` (..., K, n) -> (..., n)."""
    return np.max(np.abs(np.asarray(tau, dtype=float)), axis=-2)


def peak_power(tau, v) -> np.ndarray:
    """Peak mechanical power ``max |tau_i v_i|`` [W] per coordinate; (..., K, n) -> (..., n)."""
    return np.max(np.abs(np.asarray(tau, dtype=float) * np.asarray(v, dtype=float)), axis=-2)
