"""PID gains of eq. (17) and the closed-loop stability of eq. (19), continuous and sampled."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ppm_pin.control.gains import (
    DEFAULT_WN,
    PIDGains,
    discrete_error_matrix,
    discrete_spectral_radius,
)
from ppm_pin.errors import ParameterError, UnstableGainsError

POLE_RTOL = 1e-9
"""Relative tolerance on polynomial roots (np.roots, well separated roots)."""


def test_from_damping_is_the_papers_design():
    g = PIDGains.from_damping(zeta=0.7, wn=300.0, ki_ratio=0.2, n=2)
    assert g.kp.shape == (2,)
    assert_allclose(g.kp, [300.0**2] * 2)
    assert_allclose(g.kd, [2 * 0.7 * 300.0] * 2)
    assert_allclose(g.ki, 0.2 * g.kd * g.kp)


def test_gains_for_any_number_of_coordinates():
    one = PIDGains.from_damping(zeta=0.9, wn=200.0)  # one set for every coordinate
    assert one.n_axes == 1 and one.n_runs is None
    three = one.for_axes(3, ("a", "b", "c"))
    assert three.kp.shape == (3,)
    assert_allclose(three.kd, [2 * 0.9 * 200.0] * 3)
    per = PIDGains.from_damping(zeta=[0.9, 1.0, 1.1], wn=[100.0, 200.0, 300.0])
    assert per.n_axes == 3
    assert_allclose(per.kp, [1e4, 4e4, 9e4])
    with pytest.raises(ParameterError, match=r"given for 3 coordinates, the model has 2 \['x', 'y'\]"):
        per.for_axes(2, ("x", "y"))
    runs = PIDGains.per_run([1.0, 0.8], [100.0, 150.0], n=3)
    assert runs.kp.shape == (2, 3) and runs.n_runs == 2 and len(runs) == 2
    assert_allclose(runs.run(1).kp, [150.0**2] * 3)
    assert_allclose(runs.take([1]).kd, [[2 * 0.8 * 150.0] * 3])
    with pytest.raises(UnstableGainsError, match=r"run 1, coordinate 2 .*Ki < Kd Kp"):
        PIDGains(kp=np.ones((2, 3)), ki=[[0.5] * 3, [0.5, 0.5, 3.0]], kd=np.ones((2, 3)))
    with pytest.raises(ParameterError, match="per-run gains"):
        one.run(0)


def test_poles_solve_the_characteristic_polynomial_of_eq_19():
    g = PIDGains.from_damping(zeta=0.8, wn=250.0, ki_ratio=0.25)
    for axis, poles in enumerate(g.closed_loop_poles()):
        residual = poles**3 + g.kd[axis] * poles**2 + g.kp[axis] * poles + g.ki[axis]
        assert np.max(np.abs(residual)) < POLE_RTOL * g.ki[axis]
        assert np.all(poles.real < 0.0)
    # zeta = 0.8, Ki = 0.25 Kd Kp factors as (s + wn)(s^2 + 0.6 wn s + 0.4 wn^2): a pole at -wn.
    assert np.min(np.abs(g.closed_loop_poles()[0] + 250.0)) < POLE_RTOL * 250.0


@pytest.mark.parametrize(
    "kp, ki, kd, bound",
    [
        (1e4, 2e6, 100.0, "Ki < Kd Kp = 1000000.0"),
        (1e4, 1e3, -5.0, "Kd > 0"),
        (1e4, 0.0, 100.0, "Ki > 0"),
    ],
)
def test_routh_hurwitz_violations_raise_naming_gains_and_bound(kp, ki, kd, bound):
    with pytest.raises(UnstableGainsError) as info:
        PIDGains(kp=kp, ki=ki, kd=kd)
    assert bound in str(info.value)
    assert f"Kp={kp!r}" in str(info.value)


def test_routh_bound_is_the_stability_boundary():
    """Just inside Ki < Kd Kp every pole is stable; at the bound a pair sits on the imaginary axis."""
    kp, kd = 1e4, 100.0
    inside = PIDGains(kp=kp, ki=0.999 * kd * kp, kd=kd)
    assert np.all(inside.closed_loop_poles().real < 0.0)
    at_bound = np.roots([1.0, kd, kp, kd * kp])
    assert np.min(np.abs(at_bound.real)) < 1e-6 * math.sqrt(kp)
    with pytest.raises(UnstableGainsError):
        PIDGains.from_damping(ki_ratio=1.0)


def test_sampled_loop_tends_to_the_continuous_one():
    """As T -> 0 the sampled spectral radius -> exp(max Re(s) T), with an O(T) gap."""
    g = PIDGains.from_damping()
    gaps = []
    for T in (5e-4, 2.5e-4, 1.25e-4):
        rho = discrete_spectral_radius(g, T, None)
        ideal = math.exp(-g.slowest_decay_rate() * T)
        gaps.append(abs(math.log(rho) - math.log(ideal)) / T)
    # the gap in decay rate [1/s] shrinks at least linearly with T
    assert gaps[1] < 0.6 * gaps[0] and gaps[2] < 0.6 * gaps[1]


def test_default_gains_are_stable_when_sampled_at_2khz():
    g = PIDGains.from_damping()
    assert discrete_spectral_radius(g, 1 / 2000, 2 * math.pi * 250) < 1.0
    # far too fast a loop for 2 kHz is unstable when sampled, though eq. (19) holds
    fast = PIDGains.from_damping(wn=8 * DEFAULT_WN)
    assert discrete_spectral_radius(fast, 1 / 2000, 2 * math.pi * 250) > 1.0


def test_discrete_matrix_state_layout():
    g = PIDGains.from_damping()
    A = discrete_error_matrix(g, 1e-3, None)
    x = np.array([1.0, 0.0, 0.0, 1.0, 0.0])  # at rest with error 1: only Kp acts
    x1 = A @ x
    assert_allclose(x1[0], 1.0 - 0.5 * 1e-6 * g.kp[0])
    assert_allclose(x1[1], -1e-3 * g.kp[0])
    assert_allclose(x1[2], 1e-3)
