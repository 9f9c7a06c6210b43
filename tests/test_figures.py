"""Figures say their verdict: validation maps relative to the tolerance with the pass mark, a colour bar
for the Monte-Carlo damping ratio."""

from __future__ import annotations

import numpy as np
import pytest

from ppm_pin.paper.control.montecarlo import MonteCarloSpec, run_montecarlo
from ppm_pin.paper.reports.montecarlo_report import _montecarlo_plot
from ppm_pin.paper.reports.validation_report import (
    _acceleration_error_figure,
    _entry_error_figure,
    write_validation_report,
)
from ppm_pin.paper.symbolic.symbols import l, m2, m4, r2, r4
from ppm_pin.paper.validation import validate
from ppm_pin.reports.chain_validation_report import RATIO_DECADES_BELOW
from ppm_pin.validation import approve

from .validation_models import correct_terms, inject, term_model

N_STATES = 400


@pytest.fixture(scope="module")
def reports():
    good = term_model(correct_terms())
    bad = term_model(inject(correct_terms(), {("M12", 0): -(m2 * r2 + m4 * r4) / (2 * l)}, name="sign flip"))
    return {
        "good": validate(good, n_states=N_STATES, diagnose=False),
        "bad": validate(bad, n_states=N_STATES, diagnose=False),
    }


def _maps(fig):
    """``(title, image, colour-bar axes)`` of each map, in entry order."""
    out = []
    for ax in fig.axes:
        if ax.images and ax.get_title():
            cbar = ax.images[0].colorbar
            out.append((ax.get_title(), ax.images[0], cbar))
    return out


def test_a_passing_model_is_drawn_as_passing_not_as_stretched_round_off(reports):
    r = reports["good"]
    fig = _entry_error_figure(r)
    maps = _maps(fig)
    assert len(maps) == 6
    for (title, image, cbar), entry in zip(maps, ("M11", "M12", "M21", "M22", "C1", "C2")):
        assert title.startswith(f"{entry}: PASS")
        data = np.asarray(image.get_array())
        # Round-off (1e-16 kg against an allowed 1e-8 of the scale) sits at the clipped floor, far under the mark.
        assert np.all(data <= 0.0) and data.min() == -RATIO_DECADES_BELOW
        # The colour scale is the same for any passing model: it does not stretch to the round-off.
        assert image.norm.vmin == -RATIO_DECADES_BELOW and image.norm.vcenter == 0.0
        labels = [t.get_text() for t in cbar.ax.get_yticklabels()]
        assert "tol" in labels
    assert "PASSED" in fig._suptitle.get_text()


def test_a_failing_entry_is_drawn_above_the_mark_with_its_verdict(reports):
    fig = _entry_error_figure(reports["bad"])
    by_entry = {t.split(":")[0]: (t, im) for t, im, _ in _maps(fig)}
    title, image = by_entry["M12"]
    assert "FAIL" in title and np.all(np.asarray(image.get_array()) > 0.0)
    assert image.norm.vmax >= np.max(np.asarray(image.get_array()))  # the scale reaches the error
    assert "PASS" in by_entry["M21"][0]
    assert "FAILED" in fig._suptitle.get_text()


def test_the_acceleration_map_is_relative_to_the_tolerance(reports):
    for key, verdict in (("good", "PASSED"), ("bad", "FAILED")):
        fig = _acceleration_error_figure(reports[key])
        ((title, image, cbar),) = _maps(fig)
        assert verdict in title
        assert image.norm.vmin == -RATIO_DECADES_BELOW
        assert "tol" in [t.get_text() for t in cbar.ax.get_yticklabels()]


def test_report_files_are_written(reports, tmp_path):
    paths = write_validation_report(reports["bad"], tmp_path)
    assert paths["errors"].stat().st_size > 10_000 and paths["accel"].stat().st_size > 10_000


def test_montecarlo_scatter_has_a_damping_ratio_colour_bar():
    model = term_model(correct_terms())
    approval = approve(model, validate(model, n_states=N_STATES, diagnose=False))
    spec = MonteCarloSpec(n_runs=3, horizon=0.1, seed=4, chunk=3)
    fig = _montecarlo_plot(run_montecarlo(approval, spec))
    bars = [ax for ax in fig.axes if ax.get_ylabel() == "damping ratio zeta"]
    assert len(bars) == 2  # one per scatter (X and Y)
    scatters = [ax for ax in fig.axes if ax.collections and ax.get_xlabel().startswith("loop natural")]
    assert len(scatters) == 2
    for ax in scatters:
        norm = ax.collections[0].norm
        assert (norm.vmin, norm.vmax) == (min(spec.zeta), max(spec.zeta))
