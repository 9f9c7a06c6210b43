"""Settling time, end-point accuracy, peaks and the apparent mass on signals with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ppm_pin.control.metrics import end_point_accuracy, peak_force, peak_power, settling_time
from ppm_pin.errors import ParameterError
from ppm_pin.paper.control.metrics import apparent_mass

BAND = 10e-6
T0 = 0.07
DT = 1e-5
TIME_ATOL = 2 * DT**2 / 1e-3
"""Settling-time error [s] of linear interpolation on a decaying exponential of time constant
>= 1 ms sampled every DT: (DT^2 / 8) |e''| / |e'| <= DT^2 / (8 tau); taken with margin."""


def _t(end=0.2):
    return np.arange(0.0, end + DT / 2, DT)


@pytest.mark.parametrize("amplitude, tau", [(50e-6, 4e-3), (-200e-6, 1e-3), (11e-6, 10e-3)])
def test_exponential_decay_settles_at_tau_log_ratio(amplitude, tau):
    t = _t()
    e = np.where(t < T0, amplitude, amplitude * np.exp(-(t - T0) / tau))
    expected = tau * math.log(abs(amplitude) / BAND)
    assert settling_time(t, e, T0, BAND) == pytest.approx(expected, abs=TIME_ATOL)


def test_overshoot_counts_the_last_exit():
    """A decaying oscillation leaves the band several times: settling is the last entry."""
    t = _t()
    tau, w = 8e-3, 2 * math.pi * 100
    e = 60e-6 * np.exp(-(t - T0) / tau) * np.cos(w * (t - T0))
    s = settling_time(t, e, T0, BAND)
    after = t >= T0 + s + 1e-9
    assert np.all(np.abs(e[after]) <= BAND)
    just_before = (t < T0 + s) & (t > T0 + s - 1e-4)
    assert np.any(np.abs(e[just_before]) > BAND * 0.99)
    # the envelope bounds it: the last exit is before the envelope enters the band
    assert s <= tau * math.log(60e-6 / BAND) + TIME_ATOL


def test_inside_throughout_is_zero_and_never_settling_is_inf():
    t = _t()
    assert settling_time(t, 3e-6 * np.sin(400 * t), T0, BAND) == 0.0
    drift = np.where(t < 0.15, 0.0, 20e-6)  # leaves the band after settling and stays out
    assert settling_time(t, drift, T0, BAND) == math.inf


def test_batch_shape_and_axes():
    t = _t()
    e = np.stack([np.full_like(t, 1e-6), np.where(t < 0.1, 30e-6, 0.0)])
    s = settling_time(t, e, T0, BAND)
    assert s.shape == (2,)
    assert s[0] == 0.0
    assert s[1] == pytest.approx(0.1 - T0, abs=DT)


def test_start_between_samples_interpolates():
    t = np.array([0.0, 0.1, 0.2])
    e = np.array([0.0, 40e-6, 0.0])
    # |e| = 40 um at 0.1 s falls linearly to 0 at 0.2 s: it enters 10 um at 0.175 s
    assert settling_time(t, e, 0.05, BAND) == pytest.approx(0.125, abs=1e-12)


def test_end_point_accuracy_is_the_final_window_peak():
    t = _t()
    e = np.where(t < 0.18, 1e-3, 2e-6 * np.sin(2 * math.pi * 500 * t))
    assert end_point_accuracy(t, e, 0.02) == pytest.approx(2e-6, rel=1e-3)
    assert end_point_accuracy(t, e, 0.03) == pytest.approx(1e-3)


def test_peaks():
    t = _t(0.07)
    F = np.stack([5 * np.sin(90 * t), -3 * np.ones_like(t)], axis=-1)
    qd = np.stack([0.2 * np.ones_like(t), np.cos(90 * t)], axis=-1)
    assert_allclose(peak_force(F), [5.0, 3.0], rtol=1e-6)
    assert_allclose(peak_power(F, qd), [1.0, 3.0], rtol=1e-6)


def test_bad_inputs_raise():
    t = _t()
    with pytest.raises(ParameterError, match="t_start"):
        settling_time(t, np.zeros_like(t), 0.5, BAND)
    with pytest.raises(ParameterError, match="time axis"):
        settling_time(t, np.zeros(10), T0, BAND)
    with pytest.raises(
        TypeError, match="band"
    ):  # the engine's measure takes the band: no default of the paper's
        settling_time(t, np.zeros_like(t), T0)
    with pytest.raises(ParameterError, match="window"):
        end_point_accuracy(t, np.zeros_like(t), 1.0)


def test_apparent_mass_along_x_is_the_whole_moving_mass(ref, params):
    """Pushing G along X at fixed Y translates every body rigidly: the X mass is m1+m2+m3+m4+mp."""
    rng = np.random.default_rng(5)
    q = np.column_stack(
        [rng.uniform(params.d1_min, params.d1_max, 6), rng.uniform(params.d3_min, params.d3_max, 6)]
    )
    L = apparent_mass(ref, q)
    assert_allclose(L[:, 0, 0], params.moving_mass, rtol=1e-9)
    assert np.all(L[:, 1, 1] > params.moving_mass)  # along Y the links lever the sliders
