"""Progress bars: on stderr only, never in ``--json`` stdout; off when stderr is not a terminal unless asked.

The library's long functions take a ``progress`` callback; the CLI turns it into a tqdm bar through
:mod:`ppm_pin.cli.terminal`. pytest's captured stderr is not a terminal, as in CI or a log file.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ppm_pin.cli import main
from ppm_pin.errors import ArgumentTypeError

N_STATES = 64  # small validations: the bars, not the harness, are under test


def _bar_drawn(err: str, label: str) -> bool:
    return any(label in line and "%" in line for line in err.replace("\r", "\n").splitlines())


def test_validate_json_stdout_parses_and_the_bar_goes_to_stderr(capsys):
    code = main(["validate", "--model", "derived", "--n-states", str(N_STATES), "--json", "--progress"])
    assert code == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["passed"] is True
    assert _bar_drawn(err, "validating derived")
    assert "validating" not in out


def test_no_bar_when_stderr_is_not_a_terminal_or_quiet_or_no_progress(capsys):
    for extra in ([], ["--no-progress"], ["-q", "--progress"]):
        assert main(["validate", "--model", "derived", "--n-states", str(N_STATES), *extra]) == 0
        err = capsys.readouterr().err
        assert not _bar_drawn(err, "validating"), (extra, err)


def test_bench_json_stdout_parses_and_its_bar_goes_to_stderr(monkeypatch, capsys):
    from ppm_pin.benchmarking import ANCHOR, default_cases
    from ppm_pin.benchmarking import runner as runner_module

    cheap = [c for c in default_cases() if c.key in (ANCHOR, "derived_fast_one_state")]
    monkeypatch.setattr(runner_module, "default_cases", lambda: cheap)
    assert main(["bench", "--quick", "--no-mujoco", "--json", "--progress"]) == 0
    out, err = capsys.readouterr()
    assert {r["key"] for r in json.loads(out)["rows"]} == {ANCHOR, "derived_fast_one_state"}
    assert _bar_drawn(err, "bench") and "timing round" in err
    assert "timing round" not in out


def test_validate_reports_its_progress_as_fractions_up_to_one():
    from ppm_pin.paper.symbolic import paper_model
    from ppm_pin.paper.validation import validate
    from ppm_pin.paper.validation.reference_data import clear_reference_cache

    clear_reference_cache()
    seen: list[float] = []
    validate(paper_model(), n_states=N_STATES, seed=3, progress=seen.append)
    assert len(seen) > 10 and seen[-1] == 1.0
    assert all(0.0 <= a <= b <= 1.0 for a, b in zip(seen, seen[1:]))
    with pytest.raises(ArgumentTypeError, match="progress"):
        validate(paper_model(), n_states=N_STATES, progress=5)


def test_reference_in_chunks_gives_the_same_values():
    from ppm_pin.paper.parameters import Parameters
    from ppm_pin.paper.validation.reference_data import clear_reference_cache, reference_data
    from ppm_pin.paper.validation.sampling import SampleSpec

    spec = SampleSpec(n_states=97, seed=11)
    clear_reference_cache()
    whole = reference_data(Parameters.paper(), spec)
    clear_reference_cache()
    seen: list[float] = []
    chunked = reference_data(Parameters.paper(), spec, progress=seen.append)
    assert len(seen) > 1 and seen[-1] == 1.0  # in several chunks, to the end
    assert all(0.0 < a < b <= 1.0 for a, b in zip(seen, seen[1:]))
    np.testing.assert_array_equal(chunked.M, whole.M)
    np.testing.assert_array_equal(chunked.C, whole.C)


def test_benchmark_progress_texts_count_their_steps():
    from ppm_pin.benchmarking import ANCHOR, BenchConfig, default_cases, run_benchmarks

    cases = [c for c in default_cases() if c.key in (ANCHOR, "derived_fast_one_state")]
    texts: list[str] = []
    run_benchmarks(BenchConfig.tiny(), cases=cases, progress=texts.append)
    steps = [tuple(int(x) for x in t[1 : t.index("]")].split("/")) for t in texts]
    assert [i for i, _ in steps] == list(range(1, len(texts) + 1))
    assert {n for _, n in steps} == {len(texts)}


def test_step_callback_reads_the_step_counts_and_counts_plain_texts():
    import types

    from ppm_pin.cli.terminal import _step_callback

    shown: list[str] = []
    bar = types.SimpleNamespace(n=0, total=None, refresh=lambda: None)
    bar.set_postfix_str = lambda text, refresh=True: shown.append(text)
    logged: list[str] = []
    step = _step_callback(bar, logged.append)
    step("[3/7] timing round 1/3")
    assert (bar.n, bar.total, shown[-1]) == (2, 7, "timing round 1/3")
    step("validating the derived model")
    assert bar.n == 3 and shown[-1] == "validating the derived model"
    assert logged == ["[3/7] timing round 1/3", "validating the derived model"]
