"""The sampled loop of eq. (18) in the compiled core (ppm_pin.control.compiled_loop) and its law.

- The compiled law (``PidLaw``) against a plain numpy oracle of eq. (18), written here from the
  controller's documented arithmetic (the Python controller before the law moved to C++): the
  same bits for n <= 2, within rounding of ``M u`` beyond (numpy's einsum pairs its terms).
- The whole loop in the core against the Python loop (the route switched off), on mechanisms of
  our own in three formats, a single plant and a chunk of perturbed plants, with a quantising
  and noisy encoder, saturation and anti-windup, per-run options, record strides and
  ``record="state"``: every record the same to the bit.
- A run that leaves the closable set: the same typed error, or with ``on_error="truncate"`` the
  same record and failure; progress reported at the same fractions.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import ppm_pin
from ppm_pin.control import compiled_loop, simulation
from ppm_pin.control.controller import ComputedTorqueController
from ppm_pin.control.gains import PIDGains
from ppm_pin.control.plant import PerRunPlant, Plant
from ppm_pin.control.sensing import Encoder
from ppm_pin.control.simulation import simulate
from ppm_pin.control.trajectory import JointTrajectory
from ppm_pin.errors import ParameterError, PPMError
from ppm_pin.models.chain_runs import PidLaw
from ppm_pin.studies.inertia import _inertia_from_vector, _perturbed_inertias
from ppm_pin.validation import override

HERE = Path(__file__).parent / "mechanisms"
MECHANISMS = {  # file, the coordinates' offsets of the move from the reference
    "fivebar_mjcf": ("fivebar.xml", (0.15, -0.1)),
    "tripod_yaml": ("tripod_yaml/robot.urdf", (0.02, -0.01, 0.015)),
    "geared_urdfplus": ("geared_fourbar_urdfplus.urdf", (0.8,)),
}
RATE = 2000.0


def _oracle_update(state, opts, t, q_meas, tr, M_of):
    """Eq. (18) sampled, in numpy: the controller's documented arithmetic, one sample."""
    T = 1.0 / RATE
    q_d, qd_d, qdd_d = tr.sample(t)
    if opts["mean"]:
        qdd_d = (tr.sample(t + T)[1] - qd_d) / T
    e = q_d - q_meas
    s = e if opts["from_error"] else q_meas
    if state.get("z") is None:
        state["z"], state["s"] = np.zeros_like(e), s.copy()
        state["w"] = np.zeros_like(e) if opts["from_error"] else np.broadcast_to(qd_d, e.shape).copy()
    z, w = state["z"], state["w"]
    raw = (s - state["s"]) / T
    w = w + opts["alpha"] * (raw - w)
    rest = qd_d - w
    edot, v_hat = (w, rest) if opts["from_error"] else (rest, w)
    v_model = v_hat if opts["estimate"] else np.broadcast_to(qd_d, e.shape)
    u = qdd_d + opts["kp"] * e + opts["ki"] * z + opts["kd"] * edot
    M, C = M_of(q_meas, np.ascontiguousarray(v_model))
    demand = np.einsum("nij,nj->ni", M, u) + C
    limit = opts["limit"]
    force = np.minimum(np.maximum(demand, -limit), limit)
    saturated = np.abs(demand) > limit
    held = ~(saturated & (np.sign(e) == np.sign(demand)))
    state["z"], state["s"], state["w"] = z + T * e * held, s, w
    return force, demand, e, edot, z


@pytest.mark.parametrize("n", [1, 2, 3, 6])
@pytest.mark.parametrize("options", ["error-estimate", "measurement-profile", "sample-raw"])
def test_the_compiled_law_is_eq_18_against_a_numpy_oracle(n, options):
    """20 samples of 3 runs with a random SPD M(q, v) and bias, saturating now and then."""
    rng = np.random.default_rng(n)
    from_error, estimate = options.startswith("error"), options.endswith("estimate")
    cutoff = None if options.endswith("raw") else 2 * math.pi * 250.0
    alpha = 1.0 if cutoff is None else 1.0 - math.exp(-cutoff / RATE)
    kp, ki, kd = rng.uniform(1e4, 1e5, n), rng.uniform(1e5, 1e6, n), rng.uniform(100, 400, n)
    limit = rng.uniform(0.5, 3.0, n)
    opts = dict(
        mean=not options.startswith("sample"),
        from_error=from_error,
        estimate=estimate,
        alpha=alpha,
        kp=kp,
        ki=ki,
        kd=kd,
        limit=limit,
    )
    law = PidLaw(
        n,
        1.0 / RATE,
        kp.tolist(),
        ki.tolist(),
        kd.tolist(),
        1,
        [alpha],
        False,
        limit.tolist(),
        True,
        [float(from_error)],
        [float(estimate)],
    )
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, n))

    def M_of(q, v):
        M = (
            np.einsum("ij,kj->ik", A, A)
            + n * np.eye(n)
            + np.einsum("r,ij->rij", np.sin(q).sum(-1), B @ B.T) * 0.1
        )
        return np.ascontiguousarray(M), np.ascontiguousarray(np.cos(q) * 3.0 + v * v)

    tr = JointTrajectory(rng.normal(size=n) * 0.1, rng.normal(size=n) * 0.1, 0.004)
    state: dict = {}
    q = np.broadcast_to(tr.q0, (3, n)) + rng.normal(size=(3, n)) * 1e-3
    saturated = 0
    for k in range(20):
        t = k / RATE
        q = q + rng.normal(size=q.shape) * 1e-4
        want = _oracle_update(state, opts, t, q, tr, M_of)
        q_d, qd_d, a_d = tr.sample(t)
        if opts["mean"]:
            a_d = (tr.sample(t + 1.0 / RATE)[1] - qd_d) / (1.0 / RATE)
        e, edot, v_model = law.pre(np.ascontiguousarray(q), q_d, qd_d, a_d)
        got = (*law.post(*M_of(q, v_model)), e, edot)
        law.commit()
        force, demand, z = got[0], got[1], got[2]
        for name, a, b in zip(("force", "demand", "z"), (force, demand, z), (want[0], want[1], want[4])):
            if n <= 2:
                np.testing.assert_array_equal(a, b, err_msg=name)
            else:  # M u summed from j = 0 up; einsum pairs terms: rounding of the sum
                np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13 * np.max(np.abs(b)), err_msg=name)
        np.testing.assert_array_equal(e, want[2])
        np.testing.assert_array_equal(edot, want[3])
        saturated += int(np.sum(np.abs(demand) > limit))
    assert saturated > 0  # the saturation and anti-windup branch ran


def test_the_law_refuses_what_it_cannot_compute():
    law = PidLaw(2, 5e-4, [1.0] * 6, [1.0] * 6, [1.0] * 6, 3, [0.5], False, [1.0, 1.0], True, [1.0], [1.0])
    assert "per-run gains for 3 runs" in law.check_runs(2)
    with pytest.raises(ValueError, match="per-run gains for 3 runs"):
        law.pre(np.zeros((2, 2)), np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="without a pending sample"):
        law.post(np.zeros((3, 2, 2)), np.zeros((3, 2)))
    with pytest.raises(TypeError):
        law.pre(np.zeros((3, 2), dtype=np.float32), np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="gain_rows x n"):
        PidLaw(2, 5e-4, [1.0], [1.0], [1.0], 1, [0.5], False, [1.0, 1.0], True, [1.0], [1.0])


# ------------------------------------------------------------------------------------- the loop
def _chain(name):
    return ppm_pin.load(HERE / MECHANISMS[name][0])


def _setup(name, runs, gains_per_run=False):
    plant_model, ctl_model = _chain(name), _chain(name)
    x0 = plant_model.reference_coordinates()
    tr = JointTrajectory(x0, x0 + np.array(MECHANISMS[name][1]), 0.03)
    if runs == 1:
        plant = Plant(plant_model, data=plant_model.create_data())
    else:
        draws = _perturbed_inertias(plant_model.body_inertias(), runs, 0.1, seed=4)
        plant = PerRunPlant(
            [plant_model.with_inertias([_inertia_from_vector(v) for v in row]) for row in draws]
        )
    n = plant_model.nv
    if gains_per_run:
        gains = PIDGains.per_run(np.linspace(0.8, 1.2, runs), np.linspace(250.0, 350.0, runs))
    else:
        gains = PIDGains.from_damping(wn=2 * math.pi * 50.0)
    return plant, ctl_model, tr, gains, n


def _both(monkeypatch, make, **kw):
    """The result of the compiled route and of the Python loop, each from a fresh setup."""
    out = []
    for compiled in (True, False):
        plant, controller, tr, encoder = make()
        with monkeypatch.context() as m:
            if not compiled:
                m.setattr(simulation, "compiled_route", lambda *a, **k: None)
            else:
                assert (
                    compiled_loop.compiled_route(tr, controller, plant, encoder, kw.get("n_runs", 1), tr.n)
                    is not None
                )
            out.append(simulate(tr, controller, plant, encoder=encoder, **kw))
    return out


def _same(a, b):
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        elif f.name != "trajectory":
            assert x == y, f.name


CASES = {
    "ideal": dict(runs=1, encoder=None, limit=math.inf, options={}),
    "encoder-noise-saturation": dict(runs=1, encoder=(1e-4, 2e-5), limit=0.05, options={}),
    "chunk-per-run-options": dict(
        runs=3,
        encoder=(1e-4, np.array([0.0, 1e-5, 3e-5])),
        limit=0.2,
        options=dict(
            derivative_cutoff=np.array([1500.0, np.inf, 3000.0]),
            derivative_source=np.array(["error", "measurement", "error"]),
            velocity_source=np.array(["estimate", "estimate", "profile"]),
            feedforward=np.array(["period-mean", "sample", "period-mean"]),
        ),
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("name", sorted(MECHANISMS))
def test_the_compiled_loop_is_the_python_loop_to_the_bit(monkeypatch, name, case):
    spec = CASES[case]
    runs = spec["runs"]

    def make():
        plant, model, tr, gains, n = _setup(name, runs, gains_per_run=runs > 1)
        encoder = Encoder(resolution=None) if spec["encoder"] is None else Encoder(*spec["encoder"])
        controller = ComputedTorqueController(
            override(model, "test"), gains, rate=RATE, force_limit=spec["limit"], **spec["options"]
        )
        return plant, controller, tr, encoder

    a, b = _both(monkeypatch, make, horizon=0.045, n_runs=runs, plant_rate=2 * RATE, seed=11)
    _same(a, b)
    assert a.completed and a.max_closure_gap() < 1e-9


@pytest.mark.parametrize("record", ["state", "stride", "stretches"])
def test_the_compiled_loop_records_as_the_python_loop(monkeypatch, record):
    def make():
        plant, model, tr, gains, _ = _setup("fivebar_mjcf", 1)
        controller = ComputedTorqueController(override(model, "test"), gains, rate=RATE)
        return plant, controller, tr, Encoder(1e-4)

    kw = {"record": "state"} if record == "state" else {"record_stride": 2}
    if record == "stretches":  # the run in stretches of 7 periods: the same records
        monkeypatch.setattr(compiled_loop, "_STRETCH", 7)
    a, b = _both(monkeypatch, make, horizon=0.02, plant_rate=4 * RATE, **kw)
    _same(a, b)


@pytest.mark.parametrize("on_error", ["raise", "truncate"])
def test_a_run_leaving_the_closable_set_fails_as_in_the_python_loop(monkeypatch, on_error):
    """A move of the example five-bar's cranks apart: its loops stop closing mid-run (at 30 % of the
    way, the plant or the controller's model); the same typed error, or the same truncated record
    and failure."""
    seen: list[list[float]] = []

    def make():
        path = ppm_pin.example_file("five_bar")
        plant_model, model = ppm_pin.load(path), ppm_pin.load(path)
        x0 = plant_model.reference_coordinates()
        tr = JointTrajectory(x0, np.array([-2.07, 1.03]), 0.04)
        controller = ComputedTorqueController(override(model, "test"), rate=RATE)
        return Plant(plant_model, data=plant_model.create_data()), controller, tr, Encoder(1e-4, 1e-5)

    def progress(f):
        seen[-1].append(f)

    results, errors = [], []
    for compiled in (True, False):
        seen.append([])
        plant, controller, tr, encoder = make()
        with monkeypatch.context() as m:
            if not compiled:
                m.setattr(simulation, "compiled_route", lambda *a, **k: None)
            try:
                results.append(
                    simulate(
                        tr,
                        controller,
                        plant,
                        encoder=encoder,
                        horizon=0.06,
                        on_error=on_error,
                        progress=progress,
                        seed=2,
                    )
                )
            except PPMError as exc:
                errors.append((type(exc), str(exc)))
    if on_error == "raise":
        assert len(errors) == 2 and errors[0] == errors[1]
    else:
        assert len(results) == 2 and not results[0].completed
        assert results[0].failure == results[1].failure
        _same(results[0], results[1])
    assert seen[0] == seen[1] and seen[0]


def test_the_route_is_taken_only_where_it_is_the_same_computation():
    plant, model, tr, gains, n = _setup("fivebar_mjcf", 1)
    controller = ComputedTorqueController(override(model, "test"), gains, rate=RATE)
    enc = Encoder(1e-4)
    assert compiled_loop.compiled_route(tr, controller, plant, enc, 1, n) is not None
    shared = Plant(plant.model)  # the model's default data: the Python loop's batch order
    assert compiled_loop.compiled_route(tr, controller, shared, enc, 1, n) is None
    assert compiled_loop.compiled_route(tr, controller, plant, enc, 2, n) is None
    with pytest.raises(ParameterError, match="per-run gains for 3 runs"):
        pr = ComputedTorqueController(
            override(model, "t"), PIDGains.per_run(np.ones(3), np.full(3, 300.0)), rate=RATE
        )
        simulate(tr, pr, plant, horizon=0.01)
