"""``ppm-pin validate --reference FILE`` and ``ppm-pin bench --model FILE`` on mechanisms of our own.

The user's model in the validate tests is the same five-bar read from another format (URDF+, an
axis closure, against the MJCF file's point closure: different closure equations, the same
mechanism), once as is and once with a planted 1 % error in its velocity terms. Bad input ends
with exit code 2 and one line naming the fault, as everywhere in the CLI.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from ppm_pin.benchmarking import BenchConfig, run_benchmarks
from ppm_pin.benchmarking.cases_closed_chain import file_cases
from ppm_pin.cli import main
from ppm_pin.models.pinocchio_constraints import pinocchio_constraints

HERE = Path(__file__).parent / "mechanisms"
FIVEBAR_MJCF = HERE / "fivebar.xml"
FIVEBAR_URDFPLUS = HERE / "fivebar_urdfplus.urdf"
N_STATES = 40
PLANTED = 1.01  # the bad model's velocity terms, times the true ones

USER_MODEL = f'''
import numpy as np
import ppm_pin

_chain = ppm_pin.load({str(FIVEBAR_URDFPLUS)!r})


class FiveBar:
    """My five-bar: the URDF+ file's reduced dynamics, its C scaled by ``c_scale``."""

    def __init__(self, name, c_scale=1.0, coordinates=("hip_a", "hip_b")):
        self.name, self.c_scale, self.coordinates = name, c_scale, coordinates

    def dynamics(self, q, qd):
        M, C = _chain.dynamics(q, qd)
        return M, self.c_scale * C

    def mass_matrix(self, q):
        return self.dynamics(q, np.zeros_like(q))[0]

    def bias(self, q, qd):
        return self.dynamics(q, qd)[1]


class ThreeCoordinates(FiveBar):
    def dynamics(self, q, qd):
        n = np.atleast_2d(q).shape[0]
        return np.ones((n, 3, 3)), np.zeros((n, 3))


good = FiveBar("my five-bar")
bad = FiveBar("my five-bar, C off by 1 %", {PLANTED})
swapped = FiveBar("my five-bar, hips swapped", coordinates=("hip_b", "hip_a"))
three = ThreeCoordinates("three coordinates", coordinates=None)


def make():
    return FiveBar("made by a function")
'''

MIMIC_URDF = """<?xml version="1.0"?>
<robot name="mimic_pair">
  <link name="base"/>
  <link name="wheel_a"><inertial><origin xyz="0.02 0 0"/><mass value="1.0"/>
    <inertia ixx="2e-3" ixy="0" ixz="0" iyy="3e-3" iyz="0" izz="2e-3"/></inertial></link>
  <link name="wheel_b"><inertial><origin xyz="0.03 0 0"/><mass value="2.0"/>
    <inertia ixx="5e-3" ixy="0" ixz="0" iyy="8e-3" iyz="0" izz="5e-3"/></inertial></link>
  <joint name="a" type="revolute"><parent link="base"/><child link="wheel_a"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="b" type="revolute"><origin xyz="0.15 0 0"/><parent link="base"/><child link="wheel_b"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
    <mimic joint="a" multiplier="-0.5" offset="0.3"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def user_model(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("models") / "my_fivebar.py"
    path.write_text(USER_MODEL)
    return path


def _one_line_error(capsys, *fragments: str) -> str:
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    assert "Traceback" not in err
    assert ": error: " in err, err
    for f in fragments:
        assert f in err, (f, err)
    return err


def _validate(user_model, name, *extra):
    return main(
        [
            "validate",
            "-q",
            "--reference",
            str(FIVEBAR_MJCF),
            "--model",
            f"{user_model}:{name}",
            "--n-states",
            str(N_STATES),
            *extra,
        ]
    )


# ----------------------------------------------------------------------------- validate --reference


def test_a_correct_model_passes_against_the_file(user_model, capsys):
    assert _validate(user_model, "good", "--json") == 0
    data = json.loads(capsys.readouterr().out)
    assert data["passed"] and data["coordinates"] == ["hip_a", "hip_b"]
    assert data["n_states"] + data["dropped"] == N_STATES and data["n_states"] >= N_STATES // 2
    assert max(e["max_rel"] for e in data["entries"].values()) < 1e-10
    assert data["motion"]["a_max_abs"] < 1e-8


def test_a_function_returning_the_model_is_called(user_model, capsys):
    assert _validate(user_model, "make") == 0
    out = capsys.readouterr().out
    assert "made by a function: PASSED" in out and "independent coordinates hip_a, hip_b" in out


def test_a_planted_error_in_c_fails_where_it_is(user_model, capsys):
    assert _validate(user_model, "bad", "--json") == 1
    data = json.loads(capsys.readouterr().out)
    assert not data["passed"]
    failed = sorted(e for e, s in data["entries"].items() if not s["passed"])
    assert failed == ["C1", "C2"]
    # 1 % of C at its largest, relative to the RMS of C: between 1 % and 1 % times sqrt(N)
    for entry in ("C1", "C2"):
        max_rel = data["entries"][entry]["max_rel"]
        assert PLANTED - 1.0 <= max_rel <= (PLANTED - 1.0) * np.sqrt(data["n_states"])


def test_the_same_seed_gives_the_same_states_and_another_seed_others(user_model, capsys):
    results = []
    for seed in ("0", "0", "1"):
        assert _validate(user_model, "good", "--json", "--seed", seed) == 0
        results.append(json.loads(capsys.readouterr().out)["entries"]["M11"]["worst_q"])
    assert results[0] == results[1] and results[0] != results[2]


@pytest.mark.parametrize(
    "name, fragments",
    [
        ("swapped", ("coordinates ['hip_b', 'hip_a'] do not match", "['hip_a', 'hip_b']")),
        ("three", ("expected (", "(a model with 2 independent velocity coordinates")),
        ("missing", ("has no 'missing'", "good")),
        ("np", ("is not a dynamics model",)),
    ],
)
def test_a_model_that_does_not_fit_the_reference_is_refused(user_model, capsys, name, fragments):
    assert _validate(user_model, name) == 2
    _one_line_error(capsys, *fragments)


def test_validate_file_faults(user_model, tmp_path, capsys):
    bad_format = tmp_path / "robot.txt"
    bad_format.write_text("not a robot")
    broken = tmp_path / "broken.py"
    broken.write_text("raise RuntimeError('my bug')\n")
    spec = f"{user_model}:good"
    cases = [
        (["--reference", str(tmp_path / "none.xml"), "--model", spec], ("none.xml: no such file",)),
        (["--reference", str(bad_format), "--model", spec], ("robot.txt",)),
        (["--reference", str(HERE / "fivebar_onshape.urdf"), "--model", spec], ("--actuated JOINT",)),
        (["--reference", str(HERE / "fourbar.xml"), "--model", spec], ("do not match", "['crank_joint']")),
        (["--reference", str(FIVEBAR_MJCF), "--model", "derived"], ("built-in models are the paper's",)),
        (
            ["--reference", str(FIVEBAR_MJCF), "--model", f"{tmp_path / 'none.py'}:m"],
            ("no such Python file",),
        ),
        (["--reference", str(FIVEBAR_MJCF), "--model", f"{broken}:m"], ("RuntimeError: my bug",)),
        (
            ["--reference", str(FIVEBAR_MJCF), "--model", spec, "--output", str(broken)],
            ("--output", "is a file"),
        ),
        (["--reference", str(FIVEBAR_MJCF), "--model", spec, "--span", "50"], ("--span", "<= 3.14159")),
        (["--model", spec, "--actuated", "hip_a"], ("--actuated: allowed only with --reference",)),
        (["--span", "0.1"], ("--span: allowed only with --reference",)),
        (["--model", "nonsense"], ("unknown model 'nonsense'", "PATH.py:NAME")),
    ]
    for argv, fragments in cases:
        assert main(["validate", "-q", "--n-states", "8", *argv]) == 2, argv
        _one_line_error(capsys, *fragments)


def test_states_where_the_loop_cannot_close_are_left_out(tmp_path):
    """A five-bar with rods too short to close over much of the box: those states are dropped, counted."""
    import ppm_pin
    from ppm_pin.errors import ValidationError
    from ppm_pin.validation.sampling import _sample_chain_states

    short = tmp_path / "short_fivebar.xml"
    short.write_text(FIVEBAR_MJCF.read_text().replace('pos="0.15 0 0"', 'pos="0.06 0 0"'))
    chain = ppm_pin.load(short)
    sample = _sample_chain_states(chain, 60, span=0.4, seed=2)
    assert 0 < sample.dropped <= 30 and len(sample.q) == 60 - sample.dropped
    for x in sample.q:
        assert chain.closure_error(chain.assemble(x)).max() < 1e-12
    with pytest.raises(ValidationError, match="do not close or are singular"):
        _sample_chain_states(chain, 60, span=3.0, seed=2)


# ---------------------------------------------------------------------------------- bench --model


@pytest.fixture(scope="module")
def tiny():
    return dataclasses.replace(BenchConfig.tiny(), n_states=4, rounds=1, mujoco=False)


@pytest.mark.parametrize("path", [FIVEBAR_URDFPLUS, HERE / "ballrod.xml"])
def test_bench_rows_of_a_file_are_checked_and_timed(tiny, path):
    result = run_benchmarks(tiny, cases=file_cases(path))
    keys = [r.key for r in result.rows]
    assert keys[0] == "cc_file_anchor"
    for suffix in (
        "full_state",
        "dynamics",
        "forward",
        "inverse",
        "forward_derivatives",
        "inverse_derivatives",
    ):
        assert f"cc_file_{suffix}" in keys
    for row in result.rows:
        assert row.status == "ok", (row.key, row.reason)
        assert row.check.passed and row.timing is not None
    assert result.row("cc_file_dynamics").ratio is not None  # against the file's own anchor


def test_an_axis_closure_is_anchored_as_two_points_on_its_axis():
    """Independent route: the URDF+ revolute loop as two point closures, against the MJCF point closure."""
    import ppm_pin

    axis = ppm_pin.load(FIVEBAR_URDFPLUS)
    point = ppm_pin.load(FIVEBAR_MJCF)
    cms, cds, prox, route = pinocchio_constraints(axis)
    assert len(cms) == 2 and "two points" in route
    import pinocchio as pin

    rng = np.random.default_rng(3)
    m, d = axis.model, axis.data
    for _ in range(3):
        x = axis.reference_coordinates() + rng.uniform(-0.2, 0.2, 2)
        u, F = rng.uniform(-2, 2, 2), rng.uniform(-0.5, 0.5, 2)
        q, v = axis.full_state(x, u)
        tau = np.zeros(m.nv)
        tau[axis.independent_velocity_indices] = F
        qdd = pin.constraintDynamics(m, d, q, v, tau, cms, cds, prox)
        expected = point.forward_dynamics(x, u, F)
        np.testing.assert_allclose(qdd[axis.independent_velocity_indices], expected, rtol=1e-9, atol=1e-12)


def test_bench_of_a_coupled_file_checks_through_the_inverse_dynamics(tiny, tmp_path):
    path = tmp_path / "mimic.urdf"
    path.write_text(MIMIC_URDF)
    result = run_benchmarks(tiny, cases=file_cases(path, actuated=["a"]))
    anchor = result.row("cc_file_anchor")
    assert anchor.status == "not available" and "coupling" in anchor.reason
    forward = result.row("cc_file_forward")
    assert forward.status == "ok" and "rnea" in forward.check.description and forward.ratio is None


def test_bench_cli_on_a_file(capsys):
    argv = ["bench", "-q", "--quick", "--no-mujoco", "--n-states", "3", "--rounds", "1"]
    assert main([*argv, "--model", str(HERE / "fourbar.xml"), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert {r["key"] for r in rows} >= {"cc_file_anchor", "cc_file_forward", "cc_file_inverse_derivatives"}
    assert all(r["status"] == "ok" for r in rows)


def test_bench_cli_file_faults(tmp_path, capsys):
    bad_format = tmp_path / "robot.txt"
    bad_format.write_text("not a robot")
    cases = [
        (["--model", str(tmp_path / "none.xml")], ("none.xml: no such file",)),
        (["--model", str(bad_format)], ("robot.txt",)),
        (["--model", str(HERE / "fourbar.xml"), "--actuated", "nope"], ("'nope' is not in the model",)),
        (["--actuated", "a"], ("--actuated: allowed only with --model FILE",)),
        (["--model", str(HERE / "fourbar.xml"), "--closed-form-detail"], ("--closed-form-detail",)),
    ]
    # a file without actuation (delta_onshape.urdf) is no fault since issue 23: it loads as a passive
    # mechanism (tests/test_real_file_kinds.py)
    for argv, fragments in cases:
        assert main(["bench", "-q", "--quick", *argv]) == 2, argv
        _one_line_error(capsys, *fragments)
