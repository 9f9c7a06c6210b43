"""Batched Monte-Carlo: the per-run closed-form plant against Pinocchio, batched runs against single runs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ppm_pin import Parameters, ReferenceModel
from ppm_pin.cli import main
from ppm_pin.control.gains import PIDGains
from ppm_pin.control.sensing import IDEAL_ENCODER
from ppm_pin.errors import AssemblyError, ParameterError, UnstableGainsError
from ppm_pin.paper.control.montecarlo import MonteCarloSpec, _sample_runs, run_montecarlo, validate_runs
from ppm_pin.paper.experiment import PAPER_EXPERIMENT
from ppm_pin.paper.symbolic import derived_model
from ppm_pin.paper.symbolic.perturbed import PERTURBED_PARAMETERS, PerturbedPlantModel, run_parameters
from ppm_pin.paper.validation import validate
from ppm_pin.validation import approve

from .markdown_checks import markdown_problems
from .states import box_states

MODEL_RTOL = 1e-12  # per-run closed form vs the compiled derived model (same expressions)
REFERENCE_RTOL = 1e-9  # per-run closed form vs Pinocchio at each run's parameters
TRAJECTORY_ATOL = 1e-12  # batched vs single Pinocchio-plant run [m]
METRIC_ATOL = 1e-9  # settling time [s] / accuracy [m] of the same run by the two routes
SHORT_HORIZON = 0.1  # [s]: the 70 ms move, the 20 ms accuracy window and a little more


@pytest.fixture(scope="module")
def approval():
    model = derived_model()
    return approve(model, validate(model, n_states=1024))


def _relative(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


def test_nominal_factors_reproduce_the_derived_model():
    n = 64
    q, qd = box_states(n, seed=3)
    model = PerturbedPlantModel(Parameters.paper(), np.ones((n, len(PERTURBED_PARAMETERS))))
    M, C = model.dynamics(q, qd)
    M_d, C_d = derived_model().dynamics(q, qd)
    assert _relative(M, M_d) < MODEL_RTOL and _relative(C, C_d) < MODEL_RTOL


def test_each_run_matches_pinocchio_at_its_own_parameters():
    spec = MonteCarloSpec(n_runs=6, spread=0.3, seed=11)
    factors, _, _, _ = _sample_runs(spec)
    q, qd = box_states(6, seed=5)
    F = np.random.default_rng(6).uniform(-10, 10, (6, 2))
    model = PerturbedPlantModel(Parameters.paper(), factors)
    qdd = model.forward_dynamics(q, qd, F)
    M, C = model.dynamics(q, qd)
    for i, p in enumerate(run_parameters(Parameters.paper(), factors)):
        ref = ReferenceModel(p)
        M_ref, C_ref = ref.dynamics(q[i], qd[i])
        assert _relative(M[i], M_ref) < REFERENCE_RTOL and _relative(C[i], C_ref) < REFERENCE_RTOL
        assert _relative(qdd[i], ref.forward_dynamics(q[i], qd[i], F[i])) < REFERENCE_RTOL
        # Negative control: another run's parameters are clearly different dynamics.
        other = ReferenceModel(run_parameters(Parameters.paper(), factors[[(i + 1) % 6]])[0])
        assert _relative(qdd[i], other.forward_dynamics(q[i], qd[i], F[i])) > 1e-3
    assert_allclose(model.inverse_dynamics(q, qd, qdd), F, rtol=1e-12, atol=1e-12)


def test_batched_runs_agree_with_single_pinocchio_runs(approval):
    spec = MonteCarloSpec(
        n_runs=5, horizon=SHORT_HORIZON, wn_hz=(10.0, 30.0), seed=2, encoder=IDEAL_ENCODER, chunk=2
    )
    result = run_montecarlo(approval, spec)
    runs = [1, 4]  # in two different chunks
    comparisons = validate_runs(approval, result, runs)
    for c in comparisons:
        assert c.max_q_difference < TRAJECTORY_ATOL
        assert_allclose(c.settling_time_batch, c.settling_time_pinocchio, atol=METRIC_ATOL)
        assert_allclose(c.accuracy_batch, c.accuracy_pinocchio, atol=METRIC_ATOL)
        # The chunked Monte-Carlo reports the same numbers for this run.
        assert_allclose(result.settling_time[c.run], c.settling_time_batch, atol=METRIC_ATOL)
        assert_allclose(result.accuracy[c.run], c.accuracy_batch, atol=METRIC_ATOL)
    # The low-gain runs do not all settle instantly: the comparison is not vacuous.
    assert np.max(result.max_tracking_error) > 1e-6


def test_chunking_does_not_change_results(approval):
    base = dict(n_runs=6, horizon=SHORT_HORIZON, seed=4)
    a = run_montecarlo(approval, MonteCarloSpec(chunk=6, **base))
    b = run_montecarlo(approval, MonteCarloSpec(chunk=4, **base))
    assert_allclose(a.settling_time, b.settling_time, atol=0)
    assert_allclose(a.accuracy, b.accuracy, atol=0)
    summary = a.summary()
    assert summary["n_runs"] == 6 and 0.0 <= summary["settled_fraction_x"] <= 1.0


def test_draws_are_seeded_and_within_the_spread():
    spec = MonteCarloSpec(n_runs=200, spread=0.1, seed=9)
    f1, g1, wn1, z1 = _sample_runs(spec)
    f2, _, wn2, _ = _sample_runs(spec)
    assert np.array_equal(f1, f2) and np.array_equal(wn1, wn2)
    assert np.all(np.abs(f1 - 1.0) <= 0.1) and np.all((wn1 >= 2 * np.pi * 10) & (wn1 <= 2 * np.pi * 50))
    assert_allclose(g1.kp[:, 0], wn1**2)
    assert_allclose(g1.kd[:, 1], 2 * z1 * wn1)


def test_encoder_noise_runs_but_cannot_be_compared_with_single_runs(approval):
    from ppm_pin.control.sensing import Encoder

    spec = MonteCarloSpec(
        n_runs=3,
        horizon=SHORT_HORIZON,
        encoder=Encoder(noise_std=0.1e-6, resolution=PAPER_EXPERIMENT.encoder_resolution),
        chunk=2,
    )
    result = run_montecarlo(approval, spec)
    assert np.all(np.isfinite(result.accuracy))
    with pytest.raises(ParameterError, match="noise-free"):
        validate_runs(approval, result, [0])


def test_bad_inputs_raise():
    with pytest.raises(ParameterError, match="spread"):
        MonteCarloSpec(spread=0.9)
    with pytest.raises(ParameterError, match="horizon"):
        MonteCarloSpec(horizon=0.05)
    with pytest.raises(UnstableGainsError, match="Routh-Hurwitz"):
        PIDGains(kp=np.ones((2, 2)), ki=np.full((2, 2), 5.0), kd=np.ones((2, 2)))
    model = PerturbedPlantModel(Parameters.paper(), np.ones((1, len(PERTURBED_PARAMETERS))))
    with pytest.raises(AssemblyError, match="cannot assemble"):
        model.forward_dynamics(np.array([[0.1, 0.09]]), np.zeros((1, 2)), np.zeros((1, 2)))
    with pytest.raises(ParameterError):  # a perturbed COM beyond the link length is not a valid plant
        PerturbedPlantModel(Parameters.paper(), np.array([[1, 1, 1, 1, 1, 1, 1, 2.0, 1]]))


def test_cli_montecarlo_writes_the_report(tmp_path, capsys):
    out = tmp_path / "mc"
    code = main(
        [
            "montecarlo",
            "--runs",
            "4",
            "--horizon-ms",
            str(SHORT_HORIZON * 1e3),
            "--validate-runs",
            "0",
            "--output-dir",
            str(out),
        ]
    )
    assert code == 0
    data = json.loads((out / "montecarlo.json").read_text())
    assert data["summary"]["n_runs"] == 4 and len(data["runs"]["accuracy_um"]) == 4
    assert (out / "montecarlo.png").stat().st_size > 10_000
    assert "settling time X [ms]" in (out / "montecarlo.md").read_text()
    assert markdown_problems(out / "montecarlo.md") == []
    assert "runs** of the paper's move" in capsys.readouterr().out
