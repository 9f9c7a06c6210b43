"""`ppm-pin reproduce` and `ppm-pin simulate` end to end, on a reduced study (short record, two models)."""

from __future__ import annotations

import json

import pytest

from ppm_pin.cli import main

from .markdown_checks import markdown_problems

QUICK = [
    "--models",
    "derived",
    "paper-printed",
    "--effects",
    "--wn-hz",
    "--horizon-ms",
    "95",
    "--n-states",
    "256",
]
BAND_UM = 10.0

pytestmark = pytest.mark.slow  # ~10 s: builds the derived model, validates, simulates four cases


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--output", str(out), *QUICK]) == 0
    return out


def test_report_files_and_figures(quick_report):
    assert markdown_problems(quick_report / "report.md") == []
    md = (quick_report / "report.md").read_text()
    for heading in ("Table II", "Table III", "printed model", "Figures 6-14", "linearised along the move"):
        assert heading in md
    assert "## Which non-idealities" not in md  # no effects were asked for: no empty study section
    figures = sorted(p.name for p in (quick_report / "figures").glob("*.png"))
    for n in range(6, 15):
        assert any(name.startswith(f"fig{n:02d}") for name in figures), (n, figures)
    for name in figures:
        assert f"figures/{name}" in md


def test_json_holds_the_protocol_result(quick_report):
    data = json.loads((quick_report / "report.json").read_text())
    assert data["paper"]["table_II"]["Planar manipulator"]["settling_time_x_ms"] == 34.4
    cases = {(c["group"], c["model"], c["effects"]): c for c in data["cases"]}
    protocol = cases[("models", "derived (validated)", "quantisation")]
    assert max(protocol["metrics"]["accuracy_um"]) < BAND_UM
    assert protocol["metrics"]["max_closure_gap_m"] < 1e-9
    printed = cases[("models", "paper-printed (OVERRIDE)", "quantisation")]
    assert printed["failure"] or max(printed["metrics"]["max_tracking_error_um"]) > max(
        protocol["metrics"]["max_tracking_error_um"]
    )
    assert data["findings"]["protocol_meets_band"] is True
    loop = {(c["model"], c["gains"], c["effect"]): c for c in data["linearised_loop"]}
    derived = loop[("derived (validated)", "wn = 50 Hz, zeta = 1", "ideal")]
    assert derived["stable"] and derived["rho_max"] < 1.0
    assert derived["rho_max"] == pytest.approx(derived["lti_rho"], abs=1e-4)
    # the printed model as printed (F3 along -X) destabilises the loop: what the simulation shows
    printed_loop = [v for (m, g, e), v in loop.items() if m.startswith("paper-printed") and e == "ideal"]
    assert printed_loop and not any(c["stable"] for c in printed_loop)
    assert [v["passed"] for v in data["validation"]] == [True, False]


def test_override_is_visible_in_the_report(quick_report):
    md = (quick_report / "report.md").read_text()
    assert "OVERRIDE: eqs. (8)-(14) as printed" in md


def test_simulate_refuses_a_failing_model_without_override(capsys):
    assert main(["simulate", "--model", "paper-printed", "--horizon-ms", "95"]) == 2
    assert "override" in capsys.readouterr().err.lower()


def test_simulate_writes_a_single_case_report(tmp_path, capsys):
    code = main(
        [
            "simulate",
            "--model",
            "derived",
            "--horizon-ms",
            "95",
            "--friction",
            "1",
            "2",
            "--output",
            str(tmp_path),
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "friction 1 N + 2 N s/m" in text
    data = json.loads((tmp_path / "report.json").read_text())
    assert data["cases"][0]["effects"] == "custom"
    assert (tmp_path / "figures" / "fig13_settling_x.png").is_file()


def test_simulate_takes_delay_and_lag(capsys):
    code = main(
        [
            "simulate",
            "--model",
            "derived",
            "--horizon-ms",
            "95",
            "--delay-ms",
            "0.5",
            "--actuator-lag-ms",
            "0.2",
        ]
    )
    assert code == 0
    assert "delay 0.5 ms, actuator lag 0.2 ms" in capsys.readouterr().out


def test_simulate_refuses_a_delay_off_the_plant_step(capsys):
    assert main(["simulate", "--model", "derived", "--horizon-ms", "95", "--delay-ms", "0.33"]) == 2
    err = capsys.readouterr().err
    assert "plant step h = 0.05 ms" in err and "0.33" in err


def test_reproduce_reports_the_delay_preset(tmp_path):
    args = [
        "reproduce",
        "--output",
        str(tmp_path),
        "--models",
        "derived",
        "--effects",
        "delay",
        "--wn-hz",
        "--horizon-ms",
        "95",
        "--n-states",
        "256",
    ]
    assert main(args) == 0
    md = (tmp_path / "report.md").read_text()
    assert "| delay | 0.2 um encoder, delay 0.5 ms |" in md
    assert "sampled-loop spectral radius with **delay**" in md
    data = json.loads((tmp_path / "report.json").read_text())
    delayed = [c for c in data["cases"] if c["group"] == "effects" and c["effects"] == "delay"]
    assert len(delayed) == 1 and delayed[0]["failure"] is None


def test_simulate_json_holds_the_run_and_its_settings(capsys):
    code = main(["simulate", "--model", "derived", "--horizon-ms", "95", "--wn-hz", "30", "--json", "-q"])
    assert code == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    data = json.loads(captured.out)  # stdout is JSON only
    assert data["wn_hz"] == pytest.approx(30.0) and data["horizon_ms"] == pytest.approx(95.0)
    assert data["completed"] is True and data["sampled_loop_stable"] is True
    assert max(data["metrics"]["accuracy_um"]) < BAND_UM
    assert data["start_G_mm"] == pytest.approx([109.5, 73.246])


def test_simulate_table_has_units_and_says_not_settled_in_words():
    import math
    import types

    import numpy as np

    from ppm_pin.cli.experiment_commands import format_case

    metrics = types.SimpleNamespace(
        settling_time=(math.inf, 0.0123),
        accuracy=(12.5e-6, 0.0401e-6),
        max_tracking_error=(30e-6, 1e-6),
        apparent_mass=(1.632, 8.1),
        max_joint_error=(2e-6, 3e-6),
        peak_force=(9.4512, 5.08),
        peak_power=(1.59, 0.42),
        peak_current=None,
        moving_mass=1.6320000000000001,
        max_closure_gap=3.9e-17,
    )
    case = types.SimpleNamespace(
        model_label="derived (validated)",
        effects_description="0.2 um encoder",
        wn_hz=50.0,
        ok=True,
        failure="",
        metrics=metrics,
    )
    plan = {
        "start": np.array([0.1095, 0.073246]),
        "goal": np.array([0.117, 0.074372]),
        "duration": 0.07,
        "horizon": 0.2,
        "zeta": 1.0,
        "ki_ratio": 0.1,
        "stable": True,
        "spectral_radius": 0.958,
    }
    text = format_case(case, plan)
    rows = {line.split("  ")[0]: line.split() for line in text.splitlines()}
    assert rows["settling time [ms]"][-3:] == ["not", "settled", "12.3"]
    assert rows["end-point accuracy [um]"][-2:] == ["12.500", "0.040"]
    assert rows["peak force [N]"][-2:] == ["9.45", "5.08"]
    assert "moving mass (total) [kg]  1.632" in text and "None" not in text
    assert "(109.500, 73.246) -> (117.000, 74.372) in 70 ms" in text
