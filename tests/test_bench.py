"""The benchmark runner on a tiny configuration: every row checked, a wrong result never timed.

No timed assertions: times are reported, not tested.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ppm_pin.benchmarking import (
    ANCHOR,
    BenchConfig,
    Case,
    Check,
    Prepared,
    Unavailable,
    default_cases,
    run_benchmarks,
    to_json,
    to_markdown,
)
from ppm_pin.benchmarking.cases_closed_chain import _closed_chain_cases
from ppm_pin.cli import main
from ppm_pin.errors import OptionalDependencyError
from ppm_pin.paper.models.mujoco_model import import_mujoco

EXPECTED_ROWS = {
    ANCHOR,
    "reference_mass_matrix_bias",
    "reference_dynamics",
    "reference_forward_dynamics",
    "reference_inverse_dynamics",
    "derived_fast_one_state",
    "derived_checked_one_state",
    "derived_checked_forward_one_state",
    "derived_checked_inverse_one_state",
    "derived_inverse_vectorised",
    "derived_vectorised",
    "derived_forward_vectorised",
    "pinocchio_aba",
    "pinocchio_aba_derivatives",
    "derived_forward_derivatives_vectorised",
    "derived_inverse_derivatives_vectorised",
    "derived_forward_derivatives_one_state",
    # the same rows through the numpy/math paths (compiled route off)
    "derived_checked_one_state_numpy",
    "derived_checked_forward_one_state_numpy",
    "derived_vectorised_numpy",
    "derived_forward_vectorised_numpy",
    "derived_forward_derivatives_vectorised_numpy",
    "derived_forward_derivatives_one_state_numpy",
    "c_one_call",
    "c_batched",
    "harness_cold",
    "harness_warm",
    "simulation_pinocchio",
    "simulation_pinocchio_stages",
    "simulation_closed_form",
    "mujoco_default",
    "mujoco_stiffest",
}
STARTUP_ROWS = {"startup_help", "startup_info", "startup_floor"}
EXPECTED_ROWS |= STARTUP_ROWS
EXPECTED_ROWS |= {c.key for c in _closed_chain_cases()}
# a loaded mechanism in closed loop and in Monte-Carlo studies (joblib and Dask backends)
EXPECTED_ROWS |= {"mech_five_bar_period", "mech_five_bar_montecarlo_joblib", "mech_five_bar_montecarlo_dask"}
MUJOCO_ROWS = {"mujoco_default", "mujoco_stiffest"}


@pytest.fixture(scope="module")
def tiny_result():
    return run_benchmarks(BenchConfig.tiny())


def test_every_issue_row_is_present():
    assert {c.key for c in default_cases()} == EXPECTED_ROWS


def _mujoco_available() -> bool:
    try:
        import_mujoco()
    except OptionalDependencyError:
        return False
    return True


def test_tiny_run_checks_every_row(tiny_result):
    for row in tiny_result.rows:
        if row.key in MUJOCO_ROWS and not _mujoco_available():
            assert row.status == "not available" and "pip install 'ppm_pin[mujoco]'" in row.reason
            continue
        assert row.status == "ok", f"{row.key}: {row.status}: {row.reason}"
        assert row.check.passed and row.check.error <= row.check.tolerance
        assert (
            row.timing.rounds >= 1 and row.timing.median_ns > 0 and row.timing.min_ns <= row.timing.median_ns
        )
    assert tiny_result.all_checks_passed


def test_ratios_are_against_the_anchor(tiny_result):
    anchor = tiny_result.row(ANCHOR)
    assert anchor.ratio == pytest.approx(1.0)
    for row in tiny_result.rows:
        if row.ok:  # rows of another mechanism name their own anchor row
            base = tiny_result.row(row.extra.get("anchor", ANCHOR))
            assert row.ratio == pytest.approx(row.per_evaluation_ns / base.timing.median_ns)


def test_closed_chain_rows_cover_every_engine_mechanism():
    from ppm_pin.benchmarking.cases_closed_chain import MECHANISMS

    keys = {c.key for c in _closed_chain_cases()}
    for name in MECHANISMS:
        for what in ("full_state", "forward_derivatives", "inverse_derivatives"):
            assert f"cc_{name}_{what}" in keys
        if name != "ppm":
            assert {f"cc_{name}_dynamics", f"cc_{name}_forward", f"cc_{name}_inverse"} <= keys


def test_simulation_rows_report_real_time_factor(tiny_result):
    for key in ("simulation_pinocchio", "simulation_closed_form"):
        row = tiny_result.row(key)
        assert row.extra["simulated_s"] == pytest.approx(BenchConfig.tiny().horizon)
        assert row.extra["real_time_factor"] == pytest.approx(
            row.extra["simulated_s"] / (row.timing.median_ns * 1e-9)
        )


def test_reports_render(tiny_result):
    md = to_markdown(tiny_result)
    for row in tiny_result.rows:
        assert row.label in md
    assert "constraintDynamics" in md and tiny_result.machine["cpu"] in md
    data = json.loads(to_json(tiny_result))
    assert {r["key"] for r in data["rows"]} == EXPECTED_ROWS
    assert data["machine"]["usable_cores"] >= 1 and data["machine"]["versions"]["pin"]


def _case(key, check_error, calls):
    def prepare(ctx):
        return Prepared(lambda: calls.append(key), 1, 1, Check("fake", check_error, 1e-9))

    return Case(key, key, "call", prepare)


def test_failed_check_is_not_timed():
    calls: list[str] = []

    def unavailable(ctx):
        raise Unavailable("component not there")

    def broken(ctx):
        raise RuntimeError("boom")

    cases = [
        _case(ANCHOR, 0.0, calls),
        _case("wrong", 1e-3, calls),
        _case("nan", np.nan, calls),
        Case("missing", "missing", "call", unavailable),
        Case("broken", "broken", "call", broken),
    ]
    result = run_benchmarks(BenchConfig.tiny(), cases=cases)
    assert result.row("wrong").status == "check failed" and result.row("wrong").timing is None
    assert result.row("nan").status == "check failed"
    assert result.row("missing").status == "not available" and "not there" in result.row("missing").reason
    assert result.row("broken").status == "error" and "boom" in result.row("broken").reason
    assert set(calls) == {ANCHOR}  # only the passing case ran
    assert not result.all_checks_passed


def test_mujoco_rows_say_how_to_install_when_missing(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "mujoco", None)  # as in CI, which installs .[test] only
    cases = [c for c in default_cases() if c.key in MUJOCO_ROWS]
    result = run_benchmarks(BenchConfig.tiny(), cases=cases)
    for row in result.rows:
        assert row.status == "not available" and "pip install 'ppm_pin[mujoco]'" in row.reason
    assert result.all_checks_passed  # a missing optional peer is not a failure


def test_cli_bench_writes_files(tmp_path, capsys, monkeypatch):
    import ppm_pin.benchmarking.runner as runner_module

    # The CLI path on the two cheapest rows (the full tiny run is covered above).
    cheap = [c for c in default_cases() if c.key in (ANCHOR, "derived_fast_one_state")]
    monkeypatch.setattr(runner_module, "default_cases", lambda: cheap)
    md, js = tmp_path / "b.md", tmp_path / "b.json"
    assert main(["bench", "--quick", "--no-mujoco", "--markdown", str(md), "--json", str(js)]) == 0
    out = capsys.readouterr().out
    assert "pin.constraintDynamics" in out
    assert md.read_text().startswith("| # | benchmark")
    assert json.loads(js.read_text())["all_checks_passed"] is True


def test_closed_form_detail_is_reported(tiny_result):
    from ppm_pin.benchmarking.closed_form_detail import closed_form_detail

    detail = closed_form_detail(n=512, repeat=1)
    assert detail["per_state_ns"] and all(v > 0 for v in detail["per_state_ns"].values())
    tiny_result.extra["closed_form_detail"] = detail
    try:
        md = to_markdown(tiny_result)
        assert "Closed-form detail" in md and "derived fast_dynamics" in md
        assert json.loads(to_json(tiny_result))["closed_form_detail"]["n"] == 512
    finally:
        del tiny_result.extra["closed_form_detail"]


def test_committed_baseline_has_every_row_checked():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "benchmarks"
    data = json.loads((root / "baseline.json").read_text())
    keys = {r["key"] for r in data["rows"]}
    # The closed-chain, start-up, Python-path, numpy-path and newer closed-form rows join the baseline at its next
    # regeneration on a quiet machine.
    python_path = {k for k in EXPECTED_ROWS if k.endswith(("_python", "_numpy"))}
    single_and_inverse = {
        "derived_checked_forward_one_state",
        "derived_checked_inverse_one_state",
        "derived_inverse_vectorised",
    }
    newer = {c.key for c in _closed_chain_cases()} | STARTUP_ROWS | python_path | single_and_inverse
    assert keys <= EXPECTED_ROWS and EXPECTED_ROWS - keys <= newer
    assert data["all_checks_passed"] and all(r["status"] == "ok" for r in data["rows"])
    assert data["machine"]["cpu"] and data["machine"]["load_average_1_5_15min"] is not None
    md = (root / "baseline.md").read_text()
    assert all(r["label"] in md for r in data["rows"])


def test_a_quick_run_says_its_targets_are_not_judged(tiny_result):
    """A tiny run (a 0.01 s simulation, 256 states) reported "met" and "MISSED" as if it measured the rates."""
    assert not tiny_result.targets_judged
    targeted = [r for r in tiny_result.rows if r.target_text]
    assert targeted
    assert all(r.target_met is None for r in targeted)
    text = to_markdown(tiny_result)
    for r in targeted:
        assert f"{r.target_text}: not judged (quick run)" in text
    assert ": met" not in text and "MISSED" not in text
    assert "Speed targets not judged" in text
    assert json.loads(to_json(tiny_result))["targets_judged"] is False


def test_a_full_configuration_judges_its_targets():
    cases = [c for c in default_cases() if c.key in (ANCHOR, "derived_fast_one_state")]
    config = BenchConfig(n_states=8, n_vectorised=256, n_harness=256, rounds=2, batch_calls=2, heavy_rounds=1)
    result = run_benchmarks(config, cases=cases)
    row = result.row("derived_fast_one_state")
    assert result.targets_judged and row.target_text and row.target_met in (True, False)
    assert ("met" if row.target_met else "MISSED") in to_markdown(result)


def test_startup_row_is_not_timed_when_its_process_fails(monkeypatch):
    from ppm_pin.benchmarking import startup_cases

    monkeypatch.setitem(startup_cases._COMMANDS, "info", (["-c", "raise SystemExit(3)"], "mass matrix"))
    assert not startup_cases._startup_case(None, "info").check.passed
    monkeypatch.setitem(startup_cases._COMMANDS, "info", (["-c", "print('no such words')"], "mass matrix"))
    assert not startup_cases._startup_case(None, "info").check.passed
    assert startup_cases._startup_case(None, "help").check.passed
