"""`ppm-pin reproduce` and `ppm-pin simulate` end to end, on a reduced study (short record, two models)."""

from __future__ import annotations

import json
import math

import numpy as np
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

    from ppm_pin.cli.simulate_command import format_case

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


# ------------------------------------------------------- Table II: settling definition and identification


def _settling_rows(data):
    """(column, axis, reading) of the report's settling readings, with the column's metrics."""
    metrics = {
        (c["model"], c["effects"]): c["metrics"]
        for c in data["cases"]
        if c["group"] == "models" and c.get("metrics") is not None
    }
    for col in data["table_ii_settling"]:
        m = metrics[(col["model"], col["effects"])]
        for k, axis in enumerate("xy"):
            yield col, axis, col["axes"][axis], m["settling_time_ms"][k]


def test_table_ii_says_why_a_settling_time_reads_zero(quick_report):
    data = json.loads((quick_report / "report.json").read_text())
    md = (quick_report / "report.md").read_text()
    rows = list(_settling_rows(data))
    assert rows, "no simulated Table II column"
    for col, axis, d, metric_ms in rows:
        assert d["settling_time_ms"] == metric_ms  # the metric itself, not a second definition
        inside_after = d["max_error_after_end_of_profile_um"] <= BAND_UM
        assert (d["reading"] == "inside") == (metric_ms == 0.0) == inside_after, (col["model"], axis, d)
        assert d["max_error_after_end_of_profile_um"] >= d["error_at_end_of_profile_um"]
        row = (
            f"| {col['model']} [{col['effects']}] | {axis.upper()} | "
            + ("0 (already in band)" if metric_ms == 0.0 else f"{metric_ms:.1f}")
            + f" | {d['error_at_end_of_profile_um']:.3g} | {d['max_error_after_end_of_profile_um']:.3g} | "
            f"{d['max_error_during_move_um']:.3g} | "
        )
        assert row in md, row
    # the default run reads 0 because its G error is inside the band at 70 ms: the report says so, with its numbers
    protocol = data["table_ii_settling"][0]["axes"]
    assert all(a["reading"] == "inside" for a in protocol.values())
    assert (
        f"simulated G error is {protocol['x']['error_at_end_of_profile_um']:.3g} / "
        f"{protocol['y']['error_at_end_of_profile_um']:.3g} um" in md
    )
    assert "0 means it never left the band" not in md  # the old note, false for a run outside during the move


@pytest.mark.parametrize(
    "name, shape",
    [
        ("inside throughout", lambda t: 2e-6 * np.sin(40 * t)),
        ("outside during the move only", lambda t: 30e-6 * np.exp(-(((t - 0.035) / 0.01) ** 2))),
        ("leaves after the profile, returns", lambda t: 25e-6 * np.exp(-(((t - 0.09) / 0.005) ** 2))),
        ("outside at the end", lambda t: 12e-6 * (t > 0.08)),
        ("exactly on the band at 70 ms", lambda t: 10e-6 * np.exp(-(((t - 0.07) / 0.002) ** 2))),
    ],
)
def test_the_settling_reading_agrees_with_the_metric(name, shape):
    from ppm_pin.control.metrics import settling_time
    from ppm_pin.paper.reports.experiment_report import settling_reading

    t = np.arange(0.0, 0.2 + 1e-12, 1e-4)
    e = np.stack([shape(t), -0.5 * shape(t)])
    band, t0 = 10e-6, 0.07  # the band of Table II exactly (10e-6, not 10 * 1e-6)
    for k, d in enumerate(settling_reading(t, e, t0, band)):
        ts = settling_time(t, e[k], t0, band)
        assert d["settling_time"] == ts
        assert (d["reading"] == "inside") == (ts == 0.0) == (d["max_after"] <= band), (name, k, d)
        assert (d["reading"] == "not settled") == math.isinf(ts) == (abs(e[k, -1]) > band)
        after = np.abs(e[k][t >= t0])
        assert d["max_after"] == pytest.approx(max(after.max(), d["error_at_start"]), abs=1e-15)
        assert d["max_during_move"] == pytest.approx(np.abs(e[k][t <= t0 + 1e-12]).max(), abs=1e-15)


def test_the_report_gives_what_identification_found(quick_report):
    from ppm_pin.paper.control.identification import identifiability, plausibility
    from ppm_pin.paper.reports.identification_report import STORED_SEARCH, conclusion, read_identification

    md = (quick_report / "report.md").read_text()
    data = json.loads((quick_report / "report.json").read_text())["identification"]
    assert data["available"] and data["source"] == str(STORED_SEARCH / "identification.json")
    found = read_identification(STORED_SEARCH)
    result = found.result
    # the closest candidate is the library's smallest fit error, with the library's residuals
    done = np.flatnonzero(result.evaluation.failed == "")
    i = int(done[np.argmin(result.fit_error[done])])
    assert data["closest"]["index"] == i and f"closest: #{i}" in md
    assert data["closest"]["residuals_units"] == pytest.approx(result.residuals[i].tolist(), rel=1e-12)
    paper = (34.4, 36.8, 1.82, 2.73)
    numbers = (*result.evaluation.settling_ms[i], *result.evaluation.accuracy_um[i])
    for k, (x, ref, r) in enumerate(zip(numbers, paper, result.residuals[i])):
        digits = 1 if k < 2 else 2
        assert f"{x:.{digits}f} ({round(x - ref, digits) + 0.0:+.{digits}f}" in md
        assert f"{abs(r):.1f} units: {'fits' if abs(r) <= 1 else 'misses'}" in md
    assert data["closest"]["implausible"] == plausibility(result.evaluation, [i])[0]
    # the identifiability summary is the identification report's own, and the rebuilt search agrees with it
    for axes, title in (("xy", "all four numbers"), ("x", "X numbers only"), ("y", "Y numbers only")):
        again = identifiability(result, result.fits(axes))
        stored = found.identifiability[title]
        assert (again.n_fits, again.n_explanations, again.combos) == (
            stored.n_fits,
            stored.n_explanations,
            stored.combos,
        )
        assert f"**{title}**: {stored.n_fits} fitting candidates, {stored.n_explanations} distinct" in md
    assert f"**Conclusion**: {conclusion(found)}" in md
    # the rebuilt search ranks as the search did: its first is the first row of the stored report's table
    stored_md = (STORED_SEARCH / "identification.md").read_text()
    first_row = stored_md.split("| # | settling X / Y (ms)", 1)[1].splitlines()[2]
    assert (
        first_row.startswith(f"| {int(result.best(1)[0])} |")
        and f"its first is #{int(result.best(1)[0])}" in md
    )
    link = "](" + str((STORED_SEARCH / "identification.md").resolve()) + ")"
    assert link in md and (STORED_SEARCH / "identification.md").is_file()
    assert md.index("## What the identification found") < md.index("## Table III")


def test_reproduce_refuses_a_missing_identification_report(tmp_path, capsys):
    args = [
        "reproduce",
        "--output",
        str(tmp_path / "out"),
        "--identification",
        str(tmp_path / "none"),
        *QUICK,
    ]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert str(tmp_path / "none") in err and "identification.json" in err
    assert (
        main(["reproduce", "--output", str(tmp_path / "out"), "--identify", "8", "--identification", "x"])
        == 2
    )
    assert "give one" in capsys.readouterr().err


def _synthetic_search(n: int = 80, seed: int = 0):
    """A search of made-up outcomes (no simulation): ten fits within precision, some failed or saturated runs."""
    from ppm_pin.paper.control.identification import (
        CATEGORICAL,
        DEFAULT_SPACE,
        LASER_RESOLUTION,
        TABLE_II_TARGET,
        BandShape,
        Evaluation,
        SearchResult,
        SearchSettings,
    )

    rng = np.random.default_rng(seed)
    space, target = DEFAULT_SPACE, TABLE_II_TARGET
    unit = rng.random((n, len(space.free)))
    values = {d.name: d.from_unit(unit[:, j]) for j, d in enumerate(space.free)}
    combos = space.combos()
    picks = rng.integers(0, len(combos), n)
    choices = {k: np.array([combos[c][k] for c in picks], dtype=object) for k in CATEGORICAL}
    settling = np.asarray(target.settling_ms) + rng.normal(0.0, 3.0, (n, 2))
    accuracy = 0.91 * rng.integers(0, 4, (n, 2)).astype(float)
    settling[:10] = np.asarray(target.settling_ms) + rng.uniform(-0.04, 0.04, (10, 2))
    accuracy[:10] = target.accuracy_um
    settling[12, 1] = np.inf  # not settled
    failed = np.full(n, "", dtype=object)
    failed[[3, 15]] = "stopped at t = 0.0350 s: q_a out of the actuator box"
    accuracy[[3, 15]] = np.nan
    saturated = rng.random(n) < 0.2
    peak = np.where(saturated, 30.0, rng.uniform(5.0, 20.0, n))
    shape = BandShape(settling.copy(), np.ones((n, 2), dtype=int), rng.choice([-1, 1], (n, 2)))
    ev = Evaluation(values, choices, settling, accuracy, peak, saturated, failed, shape)
    loss = target.loss(settling, accuracy, LASER_RESOLUTION * 1e6, shape)
    return SearchResult(
        space=space,
        target=target,
        settings=SearchSettings(n_global=n, n_rounds=0, seed=seed),
        evaluation=ev,
        unit=unit,
        residuals=target.residuals(settling, accuracy),
        loss=np.where(failed == "", loss, np.inf),
        stage=np.zeros(n, dtype=int),
        seconds=1.5,
    )


def test_a_written_identification_reads_back_as_the_library_computed_it(tmp_path):
    from ppm_pin.paper.control.identification import identifiability, plausibility
    from ppm_pin.paper.reports.identification_report import (
        _reproduce_section,
        read_identification,
        write_identification_report,
    )

    result = _synthetic_search()
    write_identification_report(result, tmp_path)
    found = read_identification(tmp_path, origin="a made-up search", fresh=True)
    back = found.result
    assert np.array_equal(back.residuals, result.residuals, equal_nan=True)
    assert np.array_equal(back.loss, result.loss)
    assert np.array_equal(back.unit, result.unit) and np.array_equal(
        back.evaluation.failed, result.evaluation.failed
    )
    done = np.flatnonzero(result.evaluation.failed == "")
    order = done[np.argsort(result.fit_error[done], kind="stable")]
    assert found.closest.index == int(order[0]) and found.closest.fit_error == result.fit_error[order[0]]
    why = plausibility(result.evaluation, order)
    first_plausible = int(next(i for i, w in zip(order, why) if not w))
    assert found.closest_plausible.index == first_plausible
    assert not result.evaluation.saturated[first_plausible]
    fits = result.fits("xy")
    assert len(fits) == 9  # rows 0-9 within precision, row 3 failed
    assert found.identifiability["all four numbers"].to_dict() == identifiability(result, fits).to_dict()
    text = "\n".join(_reproduce_section(found, "identification.md"))
    assert f"all four numbers {len(fits)} (" in text
    assert f"{len(fits)} of the {len(result.loss)} searched configurations reproduce all four" in text
    assert "Read from its file, not re-run" not in text  # fresh: no caveat about a stored result


def test_a_bad_identification_report_is_a_typed_error(tmp_path):
    from ppm_pin.errors import StoredReportError
    from ppm_pin.paper.reports.identification_report import read_identification, write_identification_report

    with pytest.raises(StoredReportError, match="no such file"):
        read_identification(tmp_path / "none")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(StoredReportError, match="cannot be read as JSON"):
        read_identification(tmp_path / "bad.json")
    write_identification_report(_synthetic_search(n=40), tmp_path / "lean", include_samples=False)
    with pytest.raises(StoredReportError, match="has no samples"):
        read_identification(tmp_path / "lean")
