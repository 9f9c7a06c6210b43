"""One call of the compiled core for the runs of a Monte-Carlo chunk (one model and data per run):
the same bits as the calls run after run through each model's front, and a run the core does not
finish raised as its model raises it, its data's warm start kept as it was."""

from __future__ import annotations

import numpy as np
import pytest

import ppm_pin
from ppm_pin.control.controller import ComputedTorqueController
from ppm_pin.control.gains import PIDGains
from ppm_pin.control.moves import chain_encoder, effort_limits, joint_move
from ppm_pin.control.plant import PerRunPlant, Plant
from ppm_pin.control.simulation import simulate
from ppm_pin.description.examples import example_file
from ppm_pin.errors import AssemblyError
from ppm_pin.models.chain_runs import held_runs
from ppm_pin.studies.inertia import _inertia_from_vector, _perturbed_inertias
from ppm_pin.validation import approve, validate

RUNS = 4
H, STEPS = 5e-4, 2


@pytest.fixture(scope="module")
def five_bar():
    path = example_file("five_bar")
    plant, model = ppm_pin.load(path), ppm_pin.load(path)
    return plant, approve(model, validate(model, plant, n_states=30))


def _perturbed(plant, runs=RUNS):
    draws = _perturbed_inertias(plant.body_inertias(), runs, 0.1, seed=3)
    return [plant.with_inertias([_inertia_from_vector(v) for v in row]) for row in draws]


def _states(plant, runs=RUNS):
    rng = np.random.default_rng(0)
    x0 = plant.reference_coordinates()
    q = x0 + rng.uniform(-0.05, 0.05, (runs, plant.nv))
    qd = rng.uniform(-0.5, 0.5, (runs, plant.nv))
    F = rng.uniform(-0.2, 0.2, (runs, plant.nv))
    return q, qd, F


def test_held_runs_are_the_fronts_calls_run_after_run(five_bar):
    """Three periods in a row (warm starts carried): the gap of each assembled start, then the steps."""
    plant, _ = five_bar
    models = _perturbed(plant)
    one, each = [m.create_data() for m in models], [m.create_data() for m in models]
    q, qd, F = _states(plant)
    for _ in range(3):
        qs, qds, gaps, failed = held_runs(one, q, qd, F, H, STEPS, True)
        assert failed == -1 and qs.shape == (RUNS, STEPS, plant.nv) and gaps.shape == (RUNS,)
        for r, (m, d) in enumerate(zip(models, each)):
            row = slice(r, r + 1)
            gap = np.max(m.closure_residual(m.assemble(q[row], data=d), data=d))
            xs, us = m.rk4_held(q[row], qd[row], F[row], H, STEPS, data=d)
            assert gaps[r] == gap
            np.testing.assert_array_equal(qs[r], xs[0])
            np.testing.assert_array_equal(qds[r], us[0])
        q, qd = np.ascontiguousarray(qs[:, -1]), np.ascontiguousarray(qds[:, -1])
    qs2, _, none, _ = held_runs(one, q, qd, F, H, STEPS, False)
    assert none is None and np.all(np.isfinite(qs2))


class _Loop(PerRunPlant):
    """The same plants without the one-call period: a period is one call per run."""

    def held_period(self, *args):
        return None


def test_a_chunk_in_one_call_is_the_loop_to_the_bit(five_bar):
    plant, approval = five_bar
    x0 = plant.reference_coordinates()
    move = joint_move(plant, {"base_l": x0[0] + 0.3, "base_r": x0[1] - 0.2}, 0.05)
    gains = PIDGains.per_run(
        np.linspace(0.8, 1.2, RUNS), 2 * np.pi * np.linspace(20, 50, RUNS), 0.3, n=plant.nv
    )
    results = []
    for kind in (PerRunPlant, _Loop):
        approval.model.reset_warm_start()
        controller = ComputedTorqueController(
            approval, gains=gains, rate=2000.0, force_limit=effort_limits(plant)
        )
        runs = kind(_perturbed(plant))
        results.append(
            simulate(
                move,
                controller,
                runs,
                horizon=0.1,
                plant_rate=4000.0,
                encoder=chain_encoder(plant),
                n_runs=RUNS,
            )
        )
    for field in ("q", "v", "tau", "error", "integral", "closure_gap"):
        np.testing.assert_array_equal(getattr(results[0], field), getattr(results[1], field), err_msg=field)
    assert results[0].max_closure_gap() < 1e-9


def test_a_run_that_does_not_close_is_raised_by_its_model(five_bar):
    """The middle run leaves the closable set inside the period (its start closes, an RK4 stage does
    not): held_runs stops there and gives its index, that run's data keeps the warm start it had
    (a failed call's assemblies would move it: the next gap's last bits show it), and the chunk
    raises the model's own AssemblyError."""
    plant, _ = five_bar
    models = _perturbed(plant, 3)
    q, qd, F = _states(plant, 3)
    apart = np.array([-2.07, 1.03])  # the cranks apart: the loop cannot close
    with pytest.raises(AssemblyError):
        models[1].assemble(apart, data=models[1].create_data())
    start, rate = q.copy(), qd.copy()
    start[1] = q[1] + 0.05  # closes
    rate[1] = 2.0 * (apart - start[1]) / H  # the second stage lands on the far side
    datas = [m.create_data() for m in models]
    twin = models[1].create_data()
    for d in (datas[1], twin):  # the same history on both
        held_runs([d], q[1:2], qd[1:2], F[1:2], H, STEPS, True)
    qs, _, _, failed = held_runs(datas, start, rate, F, H, STEPS, True)
    assert failed == 1
    xs, _ = models[0].rk4_held(start[0:1], rate[0:1], F[0:1], H, STEPS, data=models[0].create_data())
    np.testing.assert_array_equal(qs[0], xs[0])  # the run before was done
    a = held_runs([datas[1]], q[1:2], qd[1:2], F[1:2], H, STEPS, True)
    b = held_runs([twin], q[1:2], qd[1:2], F[1:2], H, STEPS, True)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[2][0] == b[2][0]
    moved = models[1].create_data()  # what the failed call would leave without its warm start back
    held_runs([moved], q[1:2], qd[1:2], F[1:2], H, STEPS, True)
    models[1].assemble(start[1], data=moved)
    assert held_runs([moved], q[1:2], qd[1:2], F[1:2], H, STEPS, True)[2][0] != b[2][0]
    chunk = PerRunPlant(models)
    with pytest.raises(AssemblyError):
        chunk.held_period(start, rate, F, H, STEPS, True)


def test_a_plant_with_its_own_data_takes_a_period_in_one_call(five_bar):
    """A single plant's period (gap, then steps) through the one call is its two front calls."""
    plant, _ = five_bar
    q, qd, F = (a[:1] for a in _states(plant))
    fused = Plant(plant, data=plant.create_data())
    front = Plant(plant, data=plant.create_data())
    assert fused.one_call and Plant(plant).held_period(q, qd, F, H, STEPS, True) is None
    for _ in range(2):
        qs, qds, gaps = fused.held_period(q, qd, F, H, STEPS, True)
        gap = front.closure_gap(q)
        xs, us = front.rk4_held(q, qd, F, H, STEPS)
        np.testing.assert_array_equal(gaps, gap)
        np.testing.assert_array_equal(qs, xs)
        np.testing.assert_array_equal(qds, us)
        q, qd = np.ascontiguousarray(qs[:, -1]), np.ascontiguousarray(qds[:, -1])


def test_a_chunk_draws_its_own_runs_as_the_whole_study_would(five_bar):
    """The inertias are drawn where a chunk runs, each run from its own seed: the study's draws."""
    from ppm_pin.errors import ParameterError
    from ppm_pin.studies.montecarlo import ChainMonteCarloSpec, run_chain_montecarlo

    plant, approval = five_bar
    nominal = plant.body_inertias()
    every = _perturbed_inertias(nominal, 7, 0.2, seed=5)
    np.testing.assert_array_equal(
        _perturbed_inertias(nominal, 7, 0.2, seed=5, runs=np.array([6, 2, 0])), every[[6, 2, 0]]
    )
    with pytest.raises(ParameterError, match=r"runs must be indices in \[0, 7\)"):
        _perturbed_inertias(nominal, 7, 0.2, seed=5, runs=np.array([7]))
    x0 = plant.reference_coordinates()
    move = joint_move(plant, {"base_l": x0[0] + 0.1}, 0.03)
    spec = ChainMonteCarloSpec(n_runs=5, chunk=2, spread=0.2, horizon=0.06, seed=5)
    result = run_chain_montecarlo(example_file("five_bar"), move, approval, spec, backend="serial")
    np.testing.assert_array_equal(result.inertias, _perturbed_inertias(nominal, 5, 0.2, seed=5))
    assert not result.failed.any()
