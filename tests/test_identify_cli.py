"""`ppm-pin identify` end to end on a tiny search (report files, JSON facts, no silent overwrite)."""

from __future__ import annotations

import json

import pytest

from ppm_pin.cli import main

TINY = [
    "--samples",
    "8",
    "--rounds",
    "1",
    "--elite",
    "2",
    "--children",
    "2",
    "--check",
    "1",
    "--replicates",
    "1",
]

pytestmark = pytest.mark.slow  # validates the controller models (256 states), 12 runs, one Pinocchio check


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("identify")
    args = [
        "--seed",
        "2",
        "--n-states",
        "256",
        "--shape",
        "on",
        "--approach",
        "any",
        "short",
        "--backend",
        "joblib",
        "--workers",  # the old name of --jobs
        "2",
    ]
    assert main(["identify", "-o", str(out), *args, *TINY]) == 0
    return out


def test_report_files(report):
    md = (report / "identification.md").read_text()
    for heading in (
        "Summary",
        "Best candidates",
        "Identifiability",
        "Implausible",
        "Checks of the reported fits",
        "Figs. 13-14 shapes",
    ):
        assert heading in md
    assert (report / "identification_fit_quality.png").stat().st_size > 1000
    data = json.loads((report / "identification.json").read_text())
    assert data["target"]["settling_ms"] == [34.4, 36.8]
    assert len(data["samples"]["fit_error"]) == 8 + 1 * 2 * 2
    assert data["facts"]["checks"][0]["max_q_difference_m"] < 1e-9
    # the Figs. 13-14 shape was part of the ranking, with Y required to enter short of the goal
    assert data["facts"]["shape"]["used_in_ranking"] is True
    assert data["target"]["shape"]["approach"] == ["any", "short"]
    assert len(data["samples"]["band_entries"]) == len(data["samples"]["fit_error"])
    # where the batches ran is recorded (it does not change the numbers)
    assert data["settings"]["backend"] == "joblib" and data["settings"]["n_jobs"] == 2
    assert data["settings"]["address"] is None


def test_scheduler_needs_the_dask_backend(tmp_path, capsys):
    args = ["identify", "-o", str(tmp_path / "x"), "--scheduler", "tcp://127.0.0.1:8786", *TINY]
    assert main(args) == 2
    assert "--backend dask" in capsys.readouterr().err


def test_approach_needs_the_shape_objective(tmp_path, capsys):
    assert main(["identify", "-o", str(tmp_path / "x"), "--approach", "short", "any", *TINY]) == 2
    assert "--shape on" in capsys.readouterr().err


def test_existing_report_is_not_overwritten(report, capsys):
    # a report edited since ppm-pin wrote it is refused before any search (a user's file, not the tool's)
    md = report / "identification.md"
    md.write_text(md.read_text() + "\nmy notes\n")
    assert main(["identify", "-o", str(report), "--n-states", "256", *TINY]) == 2
    assert "identification.md" in capsys.readouterr().err
    assert md.read_text().endswith("my notes\n")
