"""Rendering of both symbolic models and the ``ppm-pin symbolic`` command."""

from __future__ import annotations

import sympy as sp

from ppm_pin.cli import main
from ppm_pin.paper.symbolic import AUXILIARY, ENTRIES, render
from ppm_pin.paper.symbolic.codegen import HEADER_NAME, SOURCE_NAME
from ppm_pin.paper.symbolic.programs import _model_entries
from ppm_pin.paper.symbolic.terms import TermSet


def test_latex_has_every_entry_in_paper_typography():
    for kind in render.MODEL_KINDS:
        latex = render.latex_model(kind)
        assert tuple(latex) == ENTRIES
        assert all(r"\theta_{2}" in latex[e] for e in ENTRIES)
    paper = render.latex_model("paper")
    assert paper["M22"].startswith("- m_{3} - m_{4}")  # printed sign kept
    assert r"\frac{m_{2} r_{2}^{2}}{l}" in paper["M11"]  # eq. (8)'s r2^2 / l2 kept
    assert "h_{1}" in paper["C1"] and "h_{2}" in paper["M12"]
    assert set(render.latex_auxiliaries()) == {"theta2", "h1", "h2"}


def test_pretty_and_markdown_blocks():
    text = render.pretty_model("paper")
    assert "eq. (11)" in text and "θ₂" in text
    md = render.markdown_block()
    assert md.count("$$") == 2 * (2 * len(ENTRIES) + 3)
    assert r"\tag{13}" in md and "Derived model" in md


def test_layout_terms_sum_to_entries_symbolically():
    """The rendered terms (auxiliaries expanded) add up exactly to the entries the numeric models compile."""
    for kind in render.MODEL_KINDS:
        rendered = render._model_terms(kind)
        terms = TermSet.from_terms(rendered, AUXILIARY)
        entries = _model_entries(kind)
        for entry in ENTRIES:
            total = terms.expand_auxiliaries(sp.Add(*(t.expr for t in terms.terms[entry])))
            assert sp.simplify(total - entries[entry]) == 0, (kind, entry)
            assert all(t.entry == entry for t in rendered[entry])
            assert [t.index for t in rendered[entry]] == list(range(len(rendered[entry])))


def test_cli_symbolic_prints_and_emits_c(tmp_path, capsys):
    assert main(["symbolic", "--latex"]) == 0
    out = capsys.readouterr().out
    assert "% paper-printed model" in out and "% derived model" in out and "M22 = - m_{3}" in out
    assert main(["symbolic", "--model", "derived", "--emit-c", str(tmp_path / "c")]) == 0
    out = capsys.readouterr().out
    assert "Derived model" in out
    assert (tmp_path / "c" / HEADER_NAME).is_file() and (tmp_path / "c" / SOURCE_NAME).is_file()
