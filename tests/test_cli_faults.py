"""The command line under bad input: bad paths, bad values, existing files, Ctrl-C.

Every case must end with its exit code (2 for bad input, 130 for Ctrl-C) and
one line on stderr naming the value and what is allowed; never a traceback,
never a silently accepted value, never a user's file overwritten. Checks
that must happen before any long work run with the long work replaced by a
function that fails the test if it is reached.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import warnings

import pytest

from ppm_pin.cli import UsageError, get_argument_parser, main
from ppm_pin.cli.outputs import _MANIFEST_NAME, _OutputFolder
from ppm_pin.cli.terminal import cli_logging

UNWRITABLE = "/proc/ppm-pin-test/x"  # refused even to root: /proc takes no new entries
STARTUP_TIMEOUT = 180.0  # [s] for a subprocess to reach its first progress line on a loaded machine
STOP_TIMEOUT = 60.0  # [s] for it to end after SIGINT


def _one_line_error(capsys, *fragments: str) -> str:
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    assert "Traceback" not in err
    assert ": error: " in err, err
    for f in fragments:
        assert f in err, (f, err)
    return err


@pytest.fixture
def no_long_work(monkeypatch):
    """Make the long steps (validation of controller models, simulations) fail the test if reached."""
    import ppm_pin.paper.control.montecarlo as montecarlo
    import ppm_pin.paper.control.study as study
    import ppm_pin.paper.symbolic as symbolic

    def reached(*args, **kwargs):
        raise AssertionError("long work started before the arguments were checked")

    monkeypatch.setattr(study, "controller_models", reached)
    monkeypatch.setattr(study, "paper_study", reached)
    monkeypatch.setattr(montecarlo, "run_montecarlo", reached)
    monkeypatch.setattr(symbolic, "derived_model", reached)
    monkeypatch.setattr(symbolic, "paper_model", reached)


# ------------------------------------------------------------------------------------------ paths

FILE_OPTIONS = [
    ["urdf", "-o"],
    ["view", "--export"],
    ["bench", "--quick", "--no-mujoco", "--markdown"],
]
FOLDER_OPTIONS = [
    ["symbolic", "--emit-c"],
    ["validate", "--output"],
    ["montecarlo", "-o"],
    ["simulate", "--output"],
    ["reproduce", "--output"],
]


@pytest.mark.parametrize("command", FILE_OPTIONS + FOLDER_OPTIONS, ids=lambda c: " ".join(c))
def test_an_unwritable_output_is_refused_at_once(command, capsys, no_long_work):
    assert main([*command, UNWRITABLE]) == 2
    _one_line_error(capsys, command[-1], "/proc/ppm-pin-test")


@pytest.mark.parametrize("command", FILE_OPTIONS + FOLDER_OPTIONS, ids=lambda c: " ".join(c))
def test_an_empty_output_path_is_refused(command, capsys, no_long_work):
    assert main([*command, ""]) == 2
    _one_line_error(capsys, command[-1], "''", "not empty")


@pytest.mark.parametrize("command", FILE_OPTIONS, ids=lambda c: " ".join(c))
def test_a_file_output_in_a_missing_folder_or_on_a_folder_is_refused(command, tmp_path, capsys, no_long_work):
    assert main([*command, str(tmp_path / "missing" / "out.txt")]) == 2
    _one_line_error(capsys, "does not exist")
    assert main([*command, str(tmp_path)]) == 2
    _one_line_error(capsys, "is a folder", "allowed: a file path")
    assert not (tmp_path / "missing").exists()


@pytest.mark.parametrize("command", FOLDER_OPTIONS, ids=lambda c: " ".join(c))
def test_a_folder_output_on_a_file_is_refused(command, tmp_path, capsys, no_long_work):
    user_file = tmp_path / "notes.txt"
    user_file.write_text("mine")
    assert main([*command, str(user_file)]) == 2
    _one_line_error(capsys, "is a file", "allowed: a folder")
    assert user_file.read_text() == "mine"


def test_a_folder_output_with_missing_parents_is_created(tmp_path):
    target = tmp_path / "a" / "b"
    folder = _OutputFolder(target, "--output")
    assert target.is_dir() and folder.clashes(["report.md"]) == []


def test_urdf_writes_into_the_current_folder_by_default(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["urdf"]) == 0
    assert (tmp_path / "ppm.urdf").read_text().startswith("<?xml")
    assert "wrote ppm.urdf" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == [_MANIFEST_NAME, "ppm.urdf"]


# ------------------------------------------------------------------------------------ existing files


def test_urdf_never_overwrites_a_users_file(tmp_path, capsys):
    target = tmp_path / "robot.urdf"
    target.write_text("my own robot")
    assert main(["urdf", "-o", str(target)]) == 2
    _one_line_error(capsys, str(target), "--force")
    assert target.read_text() == "my own robot"
    assert main(["urdf", "-o", str(target), "--force"]) == 0
    assert target.read_text().startswith("<?xml")


def test_a_file_ppm_pin_wrote_is_rewritten_but_not_once_edited(tmp_path, capsys):
    target = tmp_path / "ppm.urdf"
    assert main(["urdf", "-o", str(target)]) == 0
    assert main(["urdf", "-o", str(target)]) == 0  # its own, unchanged: fine
    target.write_text(target.read_text() + "<!-- my edit -->\n")
    capsys.readouterr()
    assert main(["urdf", "-o", str(target)]) == 2
    _one_line_error(capsys, "edited since")
    assert target.read_text().endswith("<!-- my edit -->\n")


def test_emit_c_refuses_a_hand_edited_source(tmp_path, capsys):
    from ppm_pin.paper.symbolic.codegen import SOURCE_NAME

    out = tmp_path / "c"
    assert main(["symbolic", "--model", "derived", "--emit-c", str(out)]) == 0
    source = out / SOURCE_NAME
    source.write_text(source.read_text() + "/* tuned by hand */\n")
    capsys.readouterr()
    assert main(["symbolic", "--model", "derived", "--emit-c", str(out)]) == 2
    _one_line_error(capsys, SOURCE_NAME, "--force")
    assert source.read_text().endswith("/* tuned by hand */\n")


def test_validate_refuses_a_clashing_file_before_validating(tmp_path, capsys, monkeypatch):
    import ppm_pin.validation as validation

    (tmp_path / "validation_paper-printed.md").write_text("my notes")
    monkeypatch.setattr(validation, "validate", lambda *a, **k: pytest.fail("validated before the check"))
    assert main(["validate", "--output", str(tmp_path)]) == 2
    _one_line_error(capsys, "validation_paper-printed.md", "--force")
    assert (tmp_path / "validation_paper-printed.md").read_text() == "my notes"


def test_simulate_and_reproduce_check_their_output_folder_first(tmp_path, capsys, no_long_work):
    (tmp_path / "report.md").write_text("my report")
    for command in (["simulate"], ["reproduce"]):
        assert main([*command, "--output", str(tmp_path)]) == 2
        _one_line_error(capsys, "report.md", "--force")
    assert (tmp_path / "report.md").read_text() == "my report"


def test_a_clash_found_only_at_the_end_keeps_both_files(tmp_path):
    folder = _OutputFolder(tmp_path, "--output")
    with folder.staging() as stage:
        (stage / "figures").mkdir()
        (stage / "figures" / "fig06.png").write_text("new result")
        (tmp_path / "figures").mkdir()
        (tmp_path / "figures" / "fig06.png").write_text("user's figure")
        with pytest.raises(UsageError, match="fig06.png.*the results are in"):
            folder.commit(stage)
    assert (tmp_path / "figures" / "fig06.png").read_text() == "user's figure"
    (kept,) = tmp_path.glob("ppm-pin-unsaved-*")
    assert (kept / "figures" / "fig06.png").read_text() == "new result"


def test_a_corrupt_manifest_trusts_nothing(tmp_path):
    folder = _OutputFolder(tmp_path, "--output")
    with folder.staging() as stage:
        (stage / "a.txt").write_text("ours")
        folder.commit(stage)
    assert _OutputFolder(tmp_path, "--output").clashes(["a.txt"]) == []
    (tmp_path / _MANIFEST_NAME).write_text("{not json")
    assert _OutputFolder(tmp_path, "--output").clashes(["a.txt"]) == ["a.txt"]
    manifest = {"files": {"a.txt": "0" * 64}}  # a stale digest: the file is not what was written
    (tmp_path / _MANIFEST_NAME).write_text(json.dumps(manifest))
    assert _OutputFolder(tmp_path, "--output").clashes(["a.txt"]) == ["a.txt"]


# ------------------------------------------------------------------------------------------ values

BAD_VALUES = [
    (["validate", "--seed", "-1"], "--seed", "-1", "integer >= 0"),
    (["validate", "--n-states", "0"], "--n-states", "0", ">= 1"),
    (["validate", "--tol", "nan"], "--tol", "nan", "> 0"),
    (["validate", "--model", "printed"], "--model", "printed", "paper-printed"),
    (["bench", "--rounds", "0"], "--rounds", "0", ">= 1"),
    (["bench", "--n-states", "-1"], "--n-states", "-1", ">= 1"),
    (["bench", "--quick", "--n-states", "-1"], "--n-states", "-1", ">= 1"),
    (["bench", "--heavy-rounds", "x"], "--heavy-rounds", "'x'", "integer"),
    (["view", "--repeat", "0"], "--repeat", "0", ">= 1"),
    (["view", "--repeat", "-1"], "--repeat", "-1", ">= 1"),
    (["view", "--time-scale", "0"], "--time-scale", "0", "> 0"),
    (["montecarlo", "--validate-runs", "-1"], "--validate-runs", "-1", ">= 0"),
    (["montecarlo", "--n-runs", "0"], "--n-runs", "0", ">= 1"),
    (["montecarlo", "--spread", "0.6"], "--spread", "0.6", "<= 0.5"),
    (["montecarlo", "--horizon-ms", "50"], "horizon", "0.05", "exceed"),
    (["simulate", "--duration-ms", "0"], "--duration-ms", "0", "> 0 ms"),
    (["simulate", "--horizon-ms", "60"], "--horizon-ms", "60", "> 90 ms"),
    (["simulate", "--ki-ratio", "1"], "--ki-ratio", "1", "< 1"),
    (["simulate", "--wn-hz", "inf"], "--wn-hz", "inf", "finite"),
    (["simulate", "--noise-um", "-0.1"], "--noise-um", "-0.1", ">= 0 um"),
    (["simulate", "--goal-mm", "200", "73"], "200", "", ""),
    (["simulate", "--delay-ms", "0.33"], "0.33", "plant step h = 0.05 ms", ""),
    (["simulate", "--effects", "wind"], "--effects", "wind", "quantisation"),
    (["reproduce", "--models", "paper-typo"], "--models", "paper-typo", "derived"),
    (["reproduce", "--horizon-ms", "80"], "--horizon-ms", "80", "> 90 ms"),
    (["info", "--qd", "1", "nan"], "--qd", "nan", "finite"),
]


@pytest.mark.parametrize("case", BAD_VALUES, ids=lambda c: " ".join(c[0]))
def test_a_bad_value_is_refused_in_one_line_before_any_work(case, capsys, no_long_work):
    argv, *fragments = case
    assert main(argv) == 2
    _one_line_error(capsys, *[f for f in fragments if f])


def test_an_unstable_loop_is_refused_at_once_and_named(capsys, no_long_work):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning may leak
        assert main(["simulate", "--delay-ms", "1.5"]) == 2
    _one_line_error(capsys, "spectral radius", "--allow-unstable")


def test_old_spellings_that_the_readme_uses_still_parse():
    p = get_argument_parser(["validate", "view", "simulate", "montecarlo"])
    assert p.parse_args(["validate", "--model", "paper", "--states", "7"]).n_states == 7
    assert p.parse_args(["validate", "--model", "corrected"]).model == "paper-corrected"
    assert p.parse_args(["validate", "--model", "paper"]).model == "paper-printed"
    assert p.parse_args(["view", "--q", "64.5", "124.5"]).q_mm == [64.5, 124.5]
    assert p.parse_args(["simulate", "--start", "105", "72"]).start_mm == [105.0, 72.0]
    mc = p.parse_args(["montecarlo", "--runs", "20000", "-o", "out/", "--exact-encoders"])
    assert (mc.n_runs, mc.output, mc.exact_encoder) == (20000, "out/", True)


# ------------------------------------------------------------------------------------ vocabulary

SI_UNITS = {"m", "s", "N", "kg", "rad", "m/s", "m/s^2", "N/A", "N s/m", "-"}
SUFFIXED_UNITS = {"mm": "-mm", "ms": "-ms", "um": "-um", "Hz": "-hz"}


def test_every_number_flag_follows_the_unit_rule():
    """A flag's value is SI unless its name ends in its unit; every real-valued flag states its unit."""
    import re

    parser = get_argument_parser()
    sub = next(a for a in parser._actions if a.dest == "command")  # argparse keeps subparsers here
    checked = 0
    for name, p in sub.choices.items():
        for action in p._actions:
            if getattr(action.type, "__name__", "") != "number":
                continue
            units = re.findall(r"\[([^\]]+)\]", action.help or "")
            assert units, f"{name} {action.option_strings}: no [unit] in its help"
            long_names = [o for o in action.option_strings if o.startswith("--")]
            for unit in units:
                if unit in SUFFIXED_UNITS:
                    assert long_names[0].endswith(SUFFIXED_UNITS[unit]), (name, long_names, unit)
                else:
                    assert unit in SI_UNITS, (name, long_names, unit)
                    assert not long_names[0].endswith(tuple(SUFFIXED_UNITS.values())), (name, long_names)
            checked += 1
    assert checked >= 25


def test_one_set_of_model_names_and_n_states_everywhere():
    from ppm_pin.paper.control.study import MODEL_CHOICES

    parser = get_argument_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for command in ("validate", "simulate"):
        p = sub.choices[command]
        for name in MODEL_CHOICES:
            assert p.parse_args(["--model", name]).model == name
    assert sub.choices["reproduce"].parse_args(["--models", *MODEL_CHOICES]).models == list(MODEL_CHOICES)
    options = {o for p in sub.choices.values() for a in p._actions for o in a.option_strings}
    assert "--n-states" in options and "--validation-states" not in options and "--horizon" not in options


# --------------------------------------------------------------------------------------- behaviour


def test_version_and_help_exit_0(capsys):
    from ppm_pin import __version__

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"ppm-pin {__version__}"
    assert main(["-h"]) == 0
    assert "reproduce" in capsys.readouterr().out


def _python(code: str, **kw) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, **kw)


def test_help_and_version_load_no_heavy_module():
    code = (
        "import sys\n"
        "from ppm_pin.cli import main\n"
        "assert main(['-h']) == 0 and main(['--version']) == 0\n"
        "heavy = ['numpy', 'pinocchio', 'sympy', 'matplotlib', 'yourdfpy', 'meshcat', 'scipy']\n"
        "print('HEAVY', [m for m in heavy if m in sys.modules])\n"
    )
    done = _python(code, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "HEAVY []" in done.stdout


def test_python_dash_m_runs_the_cli():
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, "-m", "ppm_pin", "--version"], capture_output=True, text=True, env=env
    )
    assert done.returncode == 0 and done.stdout.startswith("ppm-pin ")


def test_quiet_leaves_stderr_empty(tmp_path, capsys):
    assert main(["urdf", "-q", "-o", str(tmp_path / "a.urdf")]) == 0
    assert capsys.readouterr().err == ""
    assert main(["-q", "urdf", "-o", str(tmp_path / "b.urdf")]) == 0
    assert capsys.readouterr().err == ""


def test_warnings_become_one_line_without_a_source_path(capsys):
    import logging

    with cli_logging(0):
        warnings.warn("the loop is marginal", RuntimeWarning, stacklevel=1)
        logging.getLogger("ppm_pin.control").info("progress")
    err = capsys.readouterr().err
    assert err.splitlines() == ["warning: the loop is marginal (RuntimeWarning)", "progress"]
    with cli_logging(-1):
        logging.getLogger("ppm_pin.control").info("progress")
    assert capsys.readouterr().err == ""


def test_info_json_is_strict_json(capsys):
    assert main(["info", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["q_mm"][0] == pytest.approx(79.500942, abs=1e-6)
    assert len(data["mass_matrix_kg"]) == 2 and len(data["force_N"]) == 2


def test_ctrl_c_ends_with_130_and_one_line():
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen(
        # long enough that the run is still going 0.5 s after its first progress line
        [sys.executable, "-m", "ppm_pin", "simulate", "--horizon-ms", "5000"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        deadline = time.monotonic() + STARTUP_TIMEOUT
        first = proc.stderr.readline()  # the first progress line: the run has started
        assert first and time.monotonic() < deadline, first
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        _, rest = proc.communicate(timeout=STOP_TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, (first, rest)
    lines = [ln for ln in rest.splitlines() if ln.strip()]
    assert lines[-1] == "ppm-pin simulate: interrupted", rest
    assert "Traceback" not in rest


def test_importing_the_cli_and_the_models_loads_no_heavy_module():
    """Start-up: the CLI imports no numerics, and the model classes not scipy or the format readers.

    scipy.linalg (0.2-0.3 s) is imported at the first factorisation, the YAML/MJCF readers when a
    file of theirs is read.
    """
    code = (
        "import sys\n"
        "import ppm_pin.cli\n"
        "cli = [m for m in ('numpy', 'scipy', 'sympy', 'matplotlib', 'meshcat', 'tqdm') if m in sys.modules]\n"
        "from ppm_pin.models import ClosedChainModel\n"
        "from ppm_pin.paper.models import ReferenceModel\n"
        "import ppm_pin.description\n"
        "late = ('scipy', 'sympy', 'matplotlib', 'meshcat', 'yaml', 'ppm_pin.description.mjcf')\n"
        "models = [m for m in late if m in sys.modules]\n"
        "print('CLI', cli, 'MODELS', models)\n"
    )
    done = _python(code, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "CLI [] MODELS []" in done.stdout, done.stdout


def test_verbose_shows_the_debug_log_and_a_traceback_on_error(capsys, monkeypatch):
    """``-v`` is the library's debug log and, on a typed error, its traceback; the default is one line."""
    import logging

    from ppm_pin.paper import experiment

    monkeypatch.setattr(experiment, "PAPER_EXPERIMENT", experiment._Experiment(start_xy=(0.11, 0.2)))
    assert main(["info"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert main(["-v", "info"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1].startswith("ppm-pin info: error:")
    with cli_logging(1):
        logging.getLogger("ppm_pin.models").debug("a debug line")
    assert "a debug line" in capsys.readouterr().err
    with cli_logging(0):
        logging.getLogger("ppm_pin.models").debug("a debug line")
    assert capsys.readouterr().err == ""


def test_the_simulate_terminal_table_has_labels_units_and_words():
    """The metrics as a labelled table (X/Y, F1/F3, units, a few digits), 'not settled' in words."""
    import math
    import types

    from ppm_pin.cli.simulate_command import format_case

    metrics = types.SimpleNamespace(
        settling_time=(0.0344123456, math.inf),
        accuracy=(0.04003134437824407e-6, 0.01791384170168886e-6),
        max_tracking_error=(1.5e-6, 2.5e-6),
        max_joint_error=(1.0e-6, 2.0e-6),
        peak_force=(3.14159, -2.71828),
        peak_power=(0.5, 0.25),
        peak_current=None,
        moving_mass=1.6320000000000001,
        apparent_mass=(0.9, 1.1),
        max_closure_gap=1e-12,
    )
    case = types.SimpleNamespace(
        model_label="derived",
        effects_description="0.2 um encoders",
        wn_hz=60.0,
        ok=True,
        failure="",
        metrics=metrics,
    )
    plan = {
        "start": (0.1095, 0.073246),
        "goal": (0.117, 0.074372),
        "duration": 0.07,
        "horizon": 0.2,
        "zeta": 1.0,
        "ki_ratio": 0.5,
        "stable": True,
        "spectral_radius": 0.98,
    }
    text = format_case(case, plan)
    lines = text.splitlines()
    assert any(line.split()[:2] == ["G", "X"] for line in lines)
    assert any(line.split()[:3] == ["actuators", "F1", "(d1)"] for line in lines)
    settling = next(line for line in lines if line.startswith("settling time [ms]"))
    assert settling.split()[-3:] == ["34.4", "not", "settled"]
    assert "end-point accuracy [um]" in text and "0.040" in text and "moving mass (total) [kg]  1.632" in text
    assert "None" not in text and "1.6320000000000001" not in text and "inf" not in text


def test_mujoco_is_part_of_the_test_extra_so_the_peer_tests_run_in_ci():
    from importlib.metadata import requires

    # The installed distribution's metadata: the extras as pip resolves them (no TOML parser on 3.10).
    test_extra = [r for r in requires("ppm_pin") or [] if 'extra == "test"' in r]
    assert any(r.replace(" ", "").startswith("mujoco>=3.7") for r in test_extra), test_extra


def test_two_outputs_in_one_folder_both_recorded(tmp_path):
    """Two files of one run in the same folder (``bench --markdown X --json Y``), each checked
    before the run and written after it: the manifest keeps both, so the next run may overwrite
    both without --force (the second writer used to put back the first one's old hash)."""
    from ppm_pin.cli.outputs import _OutputFile

    for run in range(3):
        md = _OutputFile(tmp_path / "table.md", "--markdown")  # both constructed (checked) first
        js = _OutputFile(tmp_path / "table.json", "--json")
        md.write_text(f"table {run}\n")
        js.write_text(f'{{"run": {run}}}\n')
    manifest = json.loads((tmp_path / _MANIFEST_NAME).read_text())["files"]
    assert set(manifest) == {"table.md", "table.json"}
    assert (tmp_path / "table.md").read_text() == "table 2\n"
    assert _OutputFolder(tmp_path, "--output").clashes(["table.md", "table.json"]) == []
