"""Reports of the harness: terminal table, Markdown with PNG plots, JSON (schema), the CLI, the gate."""

from __future__ import annotations

import json

import pytest

from ppm_pin.cli import main
from ppm_pin.paper.models.closed_form import ENTRIES
from ppm_pin.paper.reports.validation_report import format_findings, format_table, write_validation_report
from ppm_pin.paper.symbolic import derived_model, paper_model
from ppm_pin.paper.validation import FINDING_KINDS, validate
from ppm_pin.paper.validation.report import _SCHEMA
from ppm_pin.validation import override
from ppm_pin.validation.checks import CHECK_KINDS

from .markdown_checks import markdown_problems

N_STATES = 300
ENGINE_CHECKS = tuple(k for k in CHECK_KINDS if k != "entries")
"""The engine's checks of ``M`` and ``C`` the harness runs (its own entry statistics stand for ``entries``)."""


def _checks_table(md: str) -> dict[str, list[str]]:
    """The rows of the Markdown report's ``## Checks`` table by check: ``[passed, measured, tolerance, evidence]``."""
    section = md.split("## Checks\n", 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in section.splitlines() if ln.startswith("| ")]
    assert rows[0].startswith("| check | passed | measured | tolerance |"), rows[0]
    return {cells[0]: cells[1:] for cells in ([c.strip() for c in r.strip("|").split("|")] for r in rows[2:])}


def _assert_checks_listed(md: str, report) -> None:
    """Each of the report's checks in the Markdown table with its measured value and its verdict."""
    assert md.index("## Checks") < md.index("## Findings")
    table = _checks_table(md)
    assert tuple(table) == tuple(c.kind for c in report.checks) == ENGINE_CHECKS
    for c in report.checks:
        passed, measured, tolerance, _ = table[c.kind]
        assert passed == ("yes" if c.passed else "**no**")
        assert float(measured) == pytest.approx(c.measured, rel=1e-3)
        assert float(tolerance) == pytest.approx(c.tolerance, rel=0.1)
    for n in report.check_notes:
        assert f"- {n}" in md


@pytest.fixture(scope="module")
def paper_report():
    return validate(paper_model(), n_states=N_STATES)


def test_terminal_table_lists_every_entry_and_verdict(paper_report):
    table = format_table(paper_report)
    for e in ENTRIES:
        assert f"\n{e} " in table
    assert "verdict: FAILED" in table
    assert "F3 defined along -X" in table
    for c in paper_report.checks:
        assert f"  {c.summary()}\n" in table
    assert table.index("checks:") < table.index("verdict: FAILED")
    findings = format_findings(paper_report)
    assert findings.count("\n") >= len(paper_report.findings)
    assert "corrected model VERIFIED" in findings


def test_markdown_png_json_written(paper_report, tmp_path):
    approval = override(paper_report.model, "test of the override banner")
    paths = write_validation_report(paper_report, tmp_path, approval=approval)
    assert set(paths) == {"errors", "accel", "markdown", "json"}
    for key in ("errors", "accel"):
        assert paths[key].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = paths["markdown"].read_text()
    assert "**OVERRIDE**" in md and "test of the override banner" in md
    assert "## Findings" in md and "## Corrected model" in md
    assert paths["errors"].name in md
    _assert_checks_listed(md, paper_report)
    # the printed model, its convention undone, is a Lagrangian model: every check passes
    assert all(c.passed for c in paper_report.checks)
    assert markdown_problems(paths["markdown"]) == []
    data = json.loads(paths["json"].read_text())
    assert data["schema"] == _SCHEMA
    assert data["passed"] is False
    assert set(data["entries"]) == set(ENTRIES)
    assert {"max_abs", "rms_abs", "max_rel", "rms_rel", "scale", "worst_q", "worst_v", "passed"} <= set(
        data["entries"]["M11"]
    )
    assert data["convention"]["signs"] == [1, -1]
    assert [f["kind"] for f in data["findings"]] == [f.kind for f in paper_report.findings]
    assert all(f["kind"] in FINDING_KINDS for f in data["findings"])
    assert data["corrected_model"]["verified"] is True
    assert data["sample"]["n_states"] == N_STATES


def test_passing_report_json_has_no_findings(tmp_path):
    report = validate(derived_model(), n_states=N_STATES)
    data = report.to_dict()
    assert data["passed"] is True and data["findings"] == [] and data["corrected_model"] is None
    json.dumps(data, allow_nan=False)
    assert [c["kind"] for c in data["checks"]] == list(ENGINE_CHECKS)
    md = write_validation_report(report, tmp_path)["markdown"].read_text()
    _assert_checks_listed(md, report)
    assert all(c.passed for c in report.checks)
    assert "| yes |" in md and "**no**" not in md


def test_cli_validate_exit_codes_and_files(tmp_path, capsys):
    assert main(["validate", "--model", "derived", "--states", str(N_STATES)]) == 0
    assert "verdict: PASSED" in capsys.readouterr().out
    code = main(["validate", "--model", "paper", "--states", str(N_STATES), "--output", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 1
    assert "[dimension] eq. (8), M11, term 3" in out
    assert (tmp_path / "validation_paper-printed.json").is_file()
    assert markdown_problems(tmp_path / "validation_paper-printed.md") == []
    assert main(["validate", "--model", "corrected", "--states", str(N_STATES)]) == 0
    assert main(["validate", "--states", "0"]) == 2  # a typed error, reported by the CLI
