"""Every report the CLI writes tells the truth about its own run, and is well-formed Markdown."""

from __future__ import annotations

import json

import pytest

from ppm_pin.cli import main

from .markdown_checks import markdown_problems

pytestmark = pytest.mark.slow  # one closed-loop run with every non-ideality (~15 s)

USER_MOVE = [
    "--start-mm",
    "105",
    "72",
    "--goal-mm",
    "112",
    "73",
    "--duration-ms",
    "80",
    "--horizon-ms",
    "110",
]


@pytest.fixture(scope="module")
def user_run(tmp_path_factory):
    import matplotlib.axes

    labels = []
    original = matplotlib.axes.Axes.axvline

    def recording(self, *args, **kwargs):
        labels.append(kwargs.get("label"))
        return original(self, *args, **kwargs)

    out = tmp_path_factory.mktemp("simulate")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(matplotlib.axes.Axes, "axvline", recording)
        command = ["simulate", "--effects", "all", *USER_MOVE, "-o", str(out), "-q"]
        assert main([*command, "--json", str(out / "run.json")]) == 0
    return out, labels


def test_the_report_is_well_formed(user_run):
    out, _ = user_run
    assert markdown_problems(out / "report.md") == []


def test_the_report_describes_the_users_move_not_the_papers(user_run):
    out, labels = user_run
    md = (out / "report.md").read_text()
    assert "(105, 72) mm to (112, 73) mm" in md and "in 80 ms" in md
    assert "The paper's protocol: G from" not in md
    assert "end of the profile (80 ms)" in md and "(70 ms)" not in md
    assert "end of profile (80 ms)" in labels and "end of profile (70 ms)" not in labels


def test_the_recorded_command_has_its_arguments(user_run):
    out, _ = user_run
    data = json.loads((out / "report.json").read_text())
    command = data["settings"]["command"]
    assert command.startswith("ppm-pin simulate --effects all --start-mm 105 72 --goal-mm 112 73")


def test_sections_without_data_are_left_out(user_run):
    out, _ = user_run
    md = (out / "report.md").read_text()
    assert "## Which non-idealities dominate settling time" not in md  # one case: no study
    assert "non-ideality study" not in md
    assert "## The paper's printed model against the derived model" not in md  # one model


def test_json_holds_the_same_metrics_as_the_report(user_run):
    out, _ = user_run
    run = json.loads((out / "run.json").read_text())
    report = json.loads((out / "report.json").read_text())
    assert run["metrics"] == report["cases"][0]["metrics"]
    assert run["start_G_mm"] == pytest.approx([105.0, 72.0], rel=1e-12)  # mm -> m -> mm round-off
    assert run["duration_ms"] == pytest.approx(80.0, rel=1e-12) and run["completed"] is True


def test_the_settling_reading_is_of_the_users_move(user_run):
    out, _ = user_run
    md = (out / "report.md").read_text()
    data = json.loads((out / "report.json").read_text())
    (col,) = data["table_ii_settling"]
    metrics = data["cases"][0]["metrics"]
    for k, axis in enumerate("xy"):
        assert col["axes"][axis]["settling_time_ms"] == metrics["settling_time_ms"][k]
    assert "| abs error at 80 ms (um) |" in md
    assert "Why the paper reads" not in md  # the paper's numbers are of its own move
    assert "## What the identification found" not in md and "identification" not in data  # simulate: none
