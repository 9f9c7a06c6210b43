"""The pieces the identification adds to control/: stiction without creep, per-run delay and lag,
the derivative and velocity switches, per-run encoder noise and the laser sensor on G."""

from __future__ import annotations

import numpy as np
import pytest

from ppm_pin.control import Plant, simulate
from ppm_pin.control.plant import Friction, StribeckFriction
from ppm_pin.control.sensing import Encoder
from ppm_pin.errors import ParameterError
from ppm_pin.paper.control import paper_move
from ppm_pin.paper.control.rig import LASER_RESOLUTION, PAPER_ENCODER, LaserSensor, paper_controller
from ppm_pin.paper.experiment import PAPER_EXPERIMENT
from ppm_pin.paper.models.reference import ReferenceModel
from ppm_pin.paper.parameters import Parameters
from ppm_pin.paper.symbolic import derived_model
from ppm_pin.validation import override

HOLD_TOL = 2e-8  # [m] drift of a slider held by stiction over 0.1 s (v_stick tau_stick = 1e-8 m)
BITWISE = 0.0


@pytest.fixture(scope="module")
def model():
    return derived_model(Parameters.paper())


@pytest.fixture(scope="module")
def approval(model):
    return override(model, "test fixture")


def _constant_force_run(model, friction, force, seconds=0.1):
    class Constant:
        rate, period, label = 2000.0, 5e-4, "constant"

        def reset(self):
            pass

        def update(self, t, q_meas, trajectory):
            from ppm_pin.control.controller import ControlStep

            F = np.broadcast_to(force, q_meas.shape).copy()
            z = np.zeros_like(q_meas)
            return ControlStep(F, F, z, z, z)

    tr = paper_move()
    return simulate(
        tr,
        Constant(),
        Plant(model, friction=friction),
        horizon=seconds,
        n_runs=1,
        record="state",
        encoder=PAPER_ENCODER,
    )


def test_stiction_holds_a_slider_below_breakaway_and_tanh_creeps(model):
    # 0.5 N on d1 against F_s = 1 N: held; the tanh law creeps at v = F v_s / F_c
    force = np.array([0.5, 0.0])
    held = _constant_force_run(model, StribeckFriction(coulomb=0.8, static=1.0), force)
    drift = np.max(np.abs(held.q[0] - held.q[0, 0]))
    assert drift < HOLD_TOL
    creep = _constant_force_run(model, Friction(coulomb=1.0), force)
    assert np.max(np.abs(creep.q[0, :, 0] - creep.q[0, 0, 0])) > 100 * HOLD_TOL


def test_stiction_breaks_away_above_static_force(model):
    force = np.array([1.5, 0.0])
    run = _constant_force_run(model, StribeckFriction(coulomb=0.8, static=1.0), force, seconds=0.02)
    assert run.q[0, -1, 0] - run.q[0, 0, 0] > 1e-5


def test_stiction_acceleration_same_on_pinocchio_plant(model):
    rng = np.random.default_rng(0)
    q = paper_move().q0 + rng.uniform(-1e-3, 1e-3, (6, 2))
    qd = rng.uniform(-2e-4, 2e-4, (6, 2))  # some inside the stick band, some not
    F = rng.uniform(-2, 2, (6, 2))
    fr = StribeckFriction(coulomb=0.5, static=0.9, viscous=3.0)
    a = Plant(model, friction=fr).acceleration(0.0, q, qd, F)
    b = Plant(ReferenceModel(Parameters.paper()), friction=fr).acceleration(0.0, q, qd, F)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)


def test_per_run_delay_and_lag_equal_scalar_runs(model, approval):
    tr = paper_move()
    delays = np.array([0.0, 0.25e-3, 0.5e-3])
    lags = np.array([0.0, 0.2e-3, 0.0])
    batch = simulate(
        tr,
        paper_controller(approval),
        Plant(model),
        horizon=0.03,
        n_runs=3,
        delay=delays,
        actuator_time_constant=lags,
        encoder=PAPER_ENCODER,
    )
    for i in range(3):
        one = simulate(
            tr,
            paper_controller(approval),
            Plant(model),
            horizon=0.03,
            delay=float(delays[i]),
            actuator_time_constant=float(lags[i]),
            encoder=PAPER_ENCODER,
        )
        np.testing.assert_allclose(batch.q[i], one.q[0], rtol=0, atol=1e-15)


def test_default_switches_are_the_old_controller(model, approval):
    tr = paper_move()
    a = simulate(tr, paper_controller(approval), Plant(model), horizon=0.02, encoder=PAPER_ENCODER)
    b = simulate(
        tr,
        paper_controller(approval, derivative_source="error", velocity_source="estimate"),
        Plant(model),
        horizon=0.02,
        encoder=PAPER_ENCODER,
    )
    np.testing.assert_array_equal(a.q, b.q)


def test_derivative_from_measurement_tracks_worse_with_filter_lag(model, approval):
    """With a 250 Hz filter on the measured velocity, the lag acts on the 0.27 m/s profile: more error."""
    tr = paper_move()
    kw = dict(horizon=0.08, encoder=PAPER_ENCODER)
    e_err = simulate(tr, paper_controller(approval), Plant(model), **kw)
    e_meas = simulate(tr, paper_controller(approval, derivative_source="measurement"), Plant(model), **kw)
    err = lambda r: np.max(np.abs(r.q[0] - r.q_des))  # noqa: E731
    assert err(e_meas) > 3 * err(e_err)
    with pytest.raises(ParameterError, match="derivative_source"):
        paper_controller(approval, derivative_source="velocity")


def test_per_run_encoder_noise(model):
    enc = Encoder(resolution=None, noise_std=np.array([0.0, 1e-6]))
    q = np.zeros((2, 2))
    m = enc.measure(q, np.random.default_rng(0))
    assert np.all(m[0] == 0.0) and np.all(m[1] != 0.0)
    with pytest.raises(ParameterError):
        Encoder(noise_std=np.array([-1.0]), resolution=PAPER_EXPERIMENT.encoder_resolution)


def test_laser_quantises_filters_and_refuses_bad_settings():
    s = LaserSensor()
    np.testing.assert_allclose(
        s.quantise(np.array([0.0, 0.5, 1.4, 2.6]) * LASER_RESOLUTION) / LASER_RESOLUTION, [0, 0, 1, 3]
    )
    t = np.arange(0, 0.01, 1e-4)
    x = np.where(t > 0.002, 1e-4, 0.0)[None]
    y = LaserSensor(resolution=None, bandwidth=500.0).measure(t, x)
    # first-order step response: 63 % after one time constant 1/(2 pi 500) s
    k = np.searchsorted(t, 0.002 + 1 / (2 * np.pi * 500))
    assert 0.55e-4 < y[0, k] < 0.72e-4
    with pytest.raises(ParameterError, match="phase"):
        LaserSensor(phase=1.0)
    with pytest.raises(ParameterError, match="bandwidth"):
        LaserSensor(bandwidth=-1.0)


def test_per_run_switches_equal_single_option_runs(model, approval):
    tr = paper_move()
    combos = [("period-mean", "error", "estimate"), ("sample", "measurement", "profile")]
    ff, ds, vs = (np.array(c, dtype=object) for c in zip(*combos))
    batch = simulate(
        tr,
        paper_controller(approval, feedforward=ff, derivative_source=ds, velocity_source=vs),
        Plant(model),
        horizon=0.03,
        n_runs=2,
        encoder=PAPER_ENCODER,
    )
    for i, (f, d, v) in enumerate(combos):
        one = simulate(
            tr,
            paper_controller(approval, feedforward=f, derivative_source=d, velocity_source=v),
            Plant(model),
            horizon=0.03,
            encoder=PAPER_ENCODER,
        )
        np.testing.assert_allclose(batch.q[i], one.q[0], rtol=0, atol=1e-15)
    with pytest.raises(ParameterError, match="feedforward"):
        paper_controller(approval, feedforward=np.array(["sample", "late"], dtype=object))


def test_per_run_derivative_cutoffs_equal_single_cutoff_runs(model, approval):
    """One batch with a cutoff per run (inf = raw difference) equals runs with that scalar cutoff."""
    tr = paper_move()
    cutoffs = np.array([2 * np.pi * 60.0, np.inf, 2 * np.pi * 900.0])
    kw = dict(horizon=0.03, encoder=Encoder(noise_std=0.0, resolution=PAPER_EXPERIMENT.encoder_resolution))
    batch = simulate(
        tr,
        paper_controller(approval, derivative_cutoff=cutoffs, derivative_source="measurement"),
        Plant(model),
        n_runs=3,
        **kw,
    )
    for i, wc in enumerate(cutoffs):
        one = simulate(
            tr,
            paper_controller(
                approval,
                derivative_cutoff=None if np.isinf(wc) else float(wc),
                derivative_source="measurement",
            ),
            Plant(model),
            **kw,
        )
        np.testing.assert_allclose(batch.q[i], one.q[0], rtol=0, atol=1e-15)
    assert np.max(np.abs(batch.q[0] - batch.q[1])) > 1e-7  # the cutoff matters
    with pytest.raises(ParameterError, match="derivative_cutoff"):
        paper_controller(approval, derivative_cutoff=np.array([100.0, -1.0]))


def test_band_shape_counts_entries_and_sides():
    """Hand-made laser errors: first entry, number of entries and the side of the last exit."""
    from ppm_pin.paper.control.identification import BandShape, ShapeTarget

    t = np.arange(0.0, 0.2, 1e-4)
    after = t - 0.07
    e = np.zeros((3, 2, t.size))
    e[0, 0] = np.where(after < 0.02, -30e-6, -2e-6)  # short of the goal, one entry at 20 ms
    e[0, 1] = np.where(after < 0.01, 20e-6, 0.0)  # beyond the goal (overshoot), one entry at 10 ms
    e[1, 0] = np.where((after > 0.005) & (after < 0.015), 15e-6, 0.0)  # inside at 70 ms, leaves, re-enters
    e[1, 1] = 0.0  # inside throughout
    e[2, 0] = np.where(
        after < 0.01, -20e-6, np.where((after > 0.015) & (after < 0.02), 12e-6, 0.0)
    )  # 2 entries
    e[2, 1] = 50e-6  # never settles
    chatter = (after > 0.03) & (after < 0.0303)  # 0.3 ms outside after settling: not an exit
    e[0, 0] = np.where(chatter, -10.5e-6, e[0, 0])
    sh = BandShape.of(t, e, np.array([1.0, 1.0]))
    np.testing.assert_allclose(sh.first_entry_ms[0], [20.0, 10.0], atol=0.11)
    np.testing.assert_array_equal(sh.entries, [[1, 1], [1, 0], [2, 0]])
    np.testing.assert_array_equal(sh.approach, [[-1, 1], [1, 0], [1, 1]])
    assert sh.first_entry_ms[1, 0] == 0.0 and np.isinf(sh.first_entry_ms[2, 1])
    settling = np.array([[20.0, 10.0], [15.0, 0.0], [20.0, np.inf]])
    np.testing.assert_array_equal(
        ShapeTarget().matches(settling, sh), [[True, True], [False, False], [False, False]]
    )
    only_short = ShapeTarget(approach=("short", "short"))
    np.testing.assert_array_equal(only_short.matches(settling, sh)[0], [True, False])
    # Y entered from the wrong side; X's first entry is its settling time (to one 0.1 ms record)
    assert only_short.loss(settling, sh)[0] == pytest.approx(only_short.side_penalty_ms**2, abs=0.1)
    # X inside at 70 ms, then out and back at 15 ms: the whole 15 ms is owed
    assert ShapeTarget().loss(settling, sh)[1] == pytest.approx(15.0**2, abs=0.1)
    with pytest.raises(ParameterError, match="approach"):
        ShapeTarget(approach=("short", "over"))


def test_stiction_force_of_a_batch_equals_each_run_alone():
    """The holding forces are computed on the slow runs only: a mixed batch equals its runs one by one."""
    rng = np.random.default_rng(7)
    n = 64
    qd = rng.uniform(-3e-4, 3e-4, (n, 2)) * (rng.random((n, 2)) < 0.7)
    M = rng.uniform(0.3, 1.0, (n, 2, 2))
    M[:, 0, 1] = M[:, 1, 0] = 0.1 * M[:, 0, 1]
    r = rng.uniform(-3.0, 3.0, (n, 2))
    fc = rng.uniform(0.0, 2.0, (n, 2))
    fr = StribeckFriction(
        coulomb=fc, static=fc * rng.uniform(1.0, 2.0, (n, 2)), viscous=rng.uniform(0, 5, (n, 2))
    )
    batch = fr.force(qd, M, r)
    slow = np.abs(qd) <= fr.stick_velocity
    assert (
        slow.all(axis=1).any() and (slow.any(axis=1) & ~slow.all(axis=1)).any() and (~slow.any(axis=1)).any()
    )
    for i in range(n):
        one = StribeckFriction(coulomb=fr.coulomb[i], static=fr.static[i], viscous=fr.viscous[i])
        np.testing.assert_array_equal(batch[i], one.force(qd[i : i + 1], M[i : i + 1], r[i : i + 1])[0])
