import numpy as np

from ppm_pin.cli import get_argument_parser, main


def test_info_prints_the_state_at_the_experiment_start(capsys):
    assert main(["info", "--qd", "0.1", "-0.1", "--qdd", "1", "2"]) == 0
    out = capsys.readouterr().out
    assert "actuated q = [d1, d3] = [ 79.500942 139.499058] mm" in out
    assert "closure residuals" in out and "reduced mass matrix M_p(q) [kg]" in out
    assert "actuator forces F = [F1, F3] [N]" in out


def test_urdf_command_writes_the_file(tmp_path, capsys):
    target = tmp_path / "ppm.urdf"
    assert main(["urdf", "-o", str(target)]) == 0
    assert target.read_text().startswith("<?xml")


def test_project_errors_become_exit_code_2(capsys, monkeypatch):
    from ppm_pin.paper import experiment

    monkeypatch.setattr(experiment, "PAPER_EXPERIMENT", experiment._Experiment(start_xy=(0.11, 0.2)))
    assert main(["info"]) == 2
    assert "unreachable" in capsys.readouterr().err


def test_parser_has_subcommands():
    parser = get_argument_parser()
    assert parser.prog == "ppm-pin"
    assert np.all([c in parser.format_help() for c in ("info", "urdf")])
