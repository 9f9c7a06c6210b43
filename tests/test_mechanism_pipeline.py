"""The whole pipeline on mechanisms of our own, each in another format: simulate, validate, Monte-Carlo, view.

- ``fivebar.xml``: a planar five-bar (MJCF, a ``connect`` closure), end effector ``tip_a``;
- ``tripod_yaml``: a spatial 3-RPS parallel robot (URDF + Gepetto ``robot.yaml``), ``tool`` frame;
- ``leg_rig_onshape.urdf``: a four-bar leg on a rig (onshape-to-robot export, actuation given on
  the command line), ``foot`` frame;
- ``geared_fourbar_urdfplus.urdf``: a four-bar driven through a 4:1 gear (URDF+ with ``<mimic>``).

Each: ``ppm-pin simulate FILE`` tracks a move (to joint targets, or a frame to a position solved
through the closed chain), ``validate FILE --model`` catches a planted error and names it,
``montecarlo FILE`` writes its distribution, ``view FILE --simulate`` exports the animated run.
The five-bar's planted errors are in a closed form written by hand (``chain_closed_forms.py``).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import ppm_pin
from ppm_pin.cli import main
from ppm_pin.control.moves import (
    DEFAULT_ANGLE_RESOLUTION,
    DEFAULT_LENGTH_RESOLUTION,
    UnactuatedCoordinatesError,
    joint_move,
    require_full_actuation,
    simulate_move,
)
from ppm_pin.errors import UnreachablePointError
from ppm_pin.models.frames import frame_jacobian, frame_positions, solve_frame_position
from ppm_pin.validation import approve, validate

from . import chain_closed_forms as cf
from .test_viewer import scene_commands

HERE = Path(__file__).parent / "mechanisms"

# name: (file, load options for the CLI, frame, move: ("to", {coordinate: offset from the reference}) or
# ("xyz", offset of the frame [m] from its reference position))
MECHANISMS = {
    "fivebar": ("fivebar.xml", [], "tip_a", ("xyz", (-0.02, -0.01, 0.0))),
    "tripod": (
        "tripod_yaml/robot.urdf",
        [],
        "tool",
        ("to", {"slide_1": 0.02, "slide_2": -0.01, "slide_3": 0.015}),
    ),
    "leg_rig": (
        "leg_rig_onshape.urdf",
        ["--actuated", "hip", "crank_joint"],
        "foot",
        ("xyz", (0.02, 0.0, 0.03)),
    ),
    "geared_fourbar": ("geared_fourbar_urdfplus.urdf", [], "knee/parent", ("to", {"motor": 1.2})),
}
DURATION_MS, HORIZON_MS = 150, 260
COUNTS = 2  # error bound in encoder counts: a matched model leaves the quantisation (measured <= 0.7)
CLOSURE_ATOL = 1e-9  # plant loop-closure gap (the core closes to 1e-10 at every RK4 stage)
IK_ATOL = 1e-8  # [m]: the frame at the solved goal vs its target


def _load(name):
    file, opts, _, _ = MECHANISMS[name]
    actuated = opts[1:] if opts else None
    return ppm_pin.load(HERE / file, **({"actuated": actuated} if actuated else {}))


def _move_arguments(name) -> tuple[list[str], object]:
    """The CLI arguments of the move and what the goal must be (coordinates, or the frame's target)."""
    chain = _load(name)
    _, _, frame, (kind, offset) = MECHANISMS[name]
    x0 = chain.reference_coordinates()
    if kind == "to":
        goal = {c: float(x0[chain.coordinates.index(c)] + d) for c, d in offset.items()}
        return ["--to", *(f"{c}={v!r}" for c, v in goal.items())], goal
    target = frame_positions(chain, x0, frame) + np.array(offset)
    return ["--frame", frame, "--to-xyz", *(repr(float(v)) for v in target)], target


def _cli_json(capsys, argv) -> tuple[int, dict]:
    code = main([*argv, "--json", "-q"] if "-q" not in argv else [*argv, "--json"])
    return code, json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("name", list(MECHANISMS))
def test_simulate_file_tracks_the_move(name, capsys):
    file, opts, frame, _ = MECHANISMS[name]
    move, goal = _move_arguments(name)
    argv = ["simulate", str(HERE / file), *opts, *move, "--duration-ms", str(DURATION_MS)]
    argv += ["--horizon-ms", str(HORIZON_MS)] + ([] if "--frame" in move else ["--frame", frame])
    code, data = _cli_json(capsys, argv)
    assert code == 0, data
    assert data["completed"] and data["validation_passed"]
    m = data["metrics"]
    chain = _load(name)
    counts = np.where(chain.linear_coordinates, DEFAULT_LENGTH_RESOLUTION, DEFAULT_ANGLE_RESOLUTION)
    for c, count in zip(chain.coordinates, counts):
        assert m["end_point_error"][c] <= COUNTS * count, (c, m["end_point_error"][c] / count)
        assert m["max_tracking_error"][c] <= COUNTS * count, (c, m["max_tracking_error"][c] / count)
        assert m["settling_time_s"][c] < (HORIZON_MS - DURATION_MS) * 1e-3 - 0.02
    assert m["max_closure_gap"] < CLOSURE_ATOL
    reached = np.array(list(data["settings"]["goal"].values()))
    if isinstance(goal, dict):  # the coordinates named went where asked, the others stayed
        for c, v in goal.items():
            assert data["settings"]["goal"][c] == pytest.approx(v, abs=1e-12)
    else:  # the frame's goal solved through the closed chain puts it on the target
        np.testing.assert_allclose(frame_positions(chain, reached, frame), goal, atol=IK_ATOL)
    # the frame moved: its end-point error is a small fraction of the distance it travelled
    travel = np.linalg.norm(
        frame_positions(chain, reached, frame) - frame_positions(chain, chain.reference_coordinates(), frame)
    )
    assert travel > 5e-3
    assert m["frame"]["end_point_error_m"] < 1e-3 * travel


PLANTED = {  # the five-bar's closed form with one error each, and the entries that must fail
    "a swapped sign (gravity along +z)": (("gravity_sign",), {"C1", "C2"}),
    "a dropped velocity term (rod_b's m J^T a0)": (("velocity", "rod_b"), {"C1", "C2"}),
    "a wrong mass (rod_a 20 % heavy)": (("mass", "rod_a", 1.2), {"M11", "M12", "M21", "M22", "C1", "C2"}),
}


@pytest.fixture(scope="module")
def closed_form_five_bar(tmp_path_factory):
    path = tmp_path_factory.mktemp("fivebar") / "five_bar.urdf"
    path.write_text(cf.five_bar().urdf())
    return path


@pytest.mark.parametrize("error", [None, *PLANTED])
def test_validate_catches_a_planted_error_in_a_five_bar_closed_form(error, closed_form_five_bar):
    drop, failing = ((), set()) if error is None else PLANTED[error]
    report = validate(cf.PlanarClosedForm(cf.five_bar(), drop=drop), ppm_pin.load(closed_form_five_bar))
    assert report.passed is (error is None)
    assert set(report.failed_entries) == failing
    for entry in failing:  # named in the mechanism's own coordinates
        assert "hip_a" in report.entry_label(entry) or "hip_b" in report.entry_label(entry)


PLANTED_MODULE = """
import numpy as np
import ppm_pin

_chain = ppm_pin.load({file!r}{options})


class Wrong:
    '''The file's own reduced dynamics with M[0, 0] written 2 % high: the planted error.'''

    name = "M11 2 % high"
    coordinates = _chain.coordinates

    def dynamics(self, q, qd):
        M, C = _chain.dynamics(q, qd)
        M = M.copy()
        M[..., 0, 0] *= 1.02
        return M, C

    def mass_matrix(self, q):
        return self.dynamics(q, np.zeros_like(q))[0]

    def bias(self, q, qd):
        return self.dynamics(q, qd)[1]


def wrong():
    return Wrong()
"""


@pytest.mark.parametrize("name", list(MECHANISMS))
def test_validate_file_names_a_planted_error(name, tmp_path, capsys):
    file, opts, _, _ = MECHANISMS[name]
    options = f", actuated={opts[1:]!r}" if opts else ""
    module = tmp_path / f"my_{name}.py"
    module.write_text(PLANTED_MODULE.format(file=str(HERE / file), options=options))
    code, data = _cli_json(
        capsys, ["validate", str(HERE / file), *opts, "--model", f"{module}:wrong", "--n-states", "40"]
    )
    assert code == 1
    assert not data["passed"]
    assert data["failed_entries"][0] == "M11"
    assert set(data["failed_entries"]) <= {"M11", *(f"C{i + 1}" for i in range(len(data["coordinates"])))}


@pytest.mark.parametrize("name", list(MECHANISMS))
def test_montecarlo_file_writes_its_distribution(name, tmp_path, capsys):
    file, opts, frame, _ = MECHANISMS[name]
    move, _ = _move_arguments(name)
    out = tmp_path / "mc"
    argv = [
        "montecarlo",
        str(HERE / file),
        *opts,
        *move,
        "--n-runs",
        "4",
        "--chunk",
        "2",
        "--backend",
        "serial",
    ]
    argv += ["--duration-ms", "100", "--horizon-ms", "200", "-o", str(out)]
    argv += [] if "--frame" in move else ["--frame", frame]
    code, data = _cli_json(capsys, argv)
    assert code == 0
    for f in ("montecarlo.md", "montecarlo.json", "montecarlo.png"):
        assert (out / f).is_file()
    written = json.loads((out / "montecarlo.json").read_text())
    chain = _load(name)
    assert list(written["summary"]["coordinates"]) == list(chain.coordinates)
    assert len(written["runs"]["wn_rad_s"]) == 4 and not any(written["runs"]["failures"])
    masses = np.array(written["runs"]["mass_kg"])  # every body of every run drawn, none the nominal
    nominal = np.array([float(i.mass) for i in chain.body_inertias()])
    moving = nominal > 0
    assert np.all(np.abs(masses[:, moving] / nominal[moving] - 1.0) <= 0.1 + 1e-12)
    assert np.all(masses[:, moving] != nominal[moving])
    assert data["summary"]["frame"]["settled_fraction"] == 1.0


@pytest.mark.parametrize("name", list(MECHANISMS))
def test_view_file_simulate_exports_the_animated_run(name, tmp_path):
    file, opts, frame, _ = MECHANISMS[name]
    move, _ = _move_arguments(name)
    page = tmp_path / "run.html"
    argv = ["-q", "view", str(HERE / file), *opts, *move, "--simulate", "--duration-ms", "100"]
    argv += ["--time-scale", "2", "--export", str(page)] + ([] if "--frame" in move else ["--frame", frame])
    assert main(argv) == 0
    commands = scene_commands(page.read_text(encoding="utf-8"))
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    tracks = {a["path"] for a in animation["animations"]}
    assert len(tracks) >= len(_load(name).bodies)  # every drawn geometry moves with the run
    assert any(c["type"] == "set_object" and c["path"].endswith("chain/path") for c in commands)


def test_the_backends_give_the_same_result(tmp_path):
    """serial, joblib (loky) and Dask distributed (a 2-worker LocalCluster) on one seed: equal arrays."""
    from ppm_pin.studies import ChainMonteCarloSpec, run_chain_montecarlo

    path = HERE / "fivebar.xml"
    plant, model = ppm_pin.load(path), ppm_pin.load(path)
    approval = approve(model, validate(model, plant, n_states=30))
    x0 = plant.reference_coordinates()
    move = joint_move(plant, {"hip_a": x0[0] + 0.2}, 0.1)
    spec = ChainMonteCarloSpec(n_runs=4, chunk=2, horizon=0.15, frame="tip_a", seed=3)
    results = {
        b: run_chain_montecarlo(path, move, approval, spec, backend=b, n_jobs=2)
        for b in ("serial", "joblib", "dask")
    }
    for b in ("joblib", "dask"):
        for field in (
            "end_point_error",
            "settling_time",
            "max_tracking_error",
            "frame_end_point_error",
            "wn",
        ):
            np.testing.assert_array_equal(
                getattr(results[b], field), getattr(results["serial"], field), err_msg=b
            )
        np.testing.assert_array_equal(results[b].inertias, results["serial"].inertias)


def test_a_mechanism_with_unactuated_coordinates_is_refused():
    leg = ppm_pin.load(HERE / "leg.xml")  # a floating trunk: six coordinates without an actuator
    with pytest.raises(UnactuatedCoordinatesError, match=r"trunk_free\.vx"):
        require_full_actuation(leg)
    ballrod = ppm_pin.load(HERE / "ballrod.xml")  # the rod's idle spin
    with pytest.raises(UnactuatedCoordinatesError, match=r"\[.ball_x.\] have none"):
        require_full_actuation(ballrod)


def test_frame_jacobian_is_the_derivative_of_the_frame_position():
    chain = _load("tripod")
    rng = np.random.default_rng(0)
    x = chain.reference_coordinates() + rng.uniform(-0.01, 0.01, chain.nq)
    J = frame_jacobian(chain, x, "tool")
    h = 1e-6
    fd = np.column_stack(
        [
            (frame_positions(chain, x + h * e, "tool") - frame_positions(chain, x - h * e, "tool")) / (2 * h)
            for e in np.eye(chain.nq)
        ]
    )
    np.testing.assert_allclose(J, fd, atol=1e-7)  # central differences of closed assemblies (1e-10 closure)
    assert np.linalg.matrix_rank(J) == 3  # height and two tilts move the tool in three directions


def test_frame_targets_out_of_reach_are_refused_with_the_closest_point():
    chain = _load("fivebar")
    p0 = frame_positions(chain, chain.reference_coordinates(), "tip_a")
    with pytest.raises(UnreachablePointError, match=r"0\.01 m away"):  # out of the five-bar's plane
        solve_frame_position(chain, "tip_a", p0 + [0.0, 0.0, 0.01])
    with pytest.raises(UnreachablePointError, match="closest point"):  # beyond the arms' reach
        solve_frame_position(chain, "tip_a", p0 + [0.2, 0.2, 0.0])


def test_simulate_move_reports_per_coordinate_units_and_the_gate():
    chain = _load("geared_fourbar")
    model = _load("geared_fourbar")
    approval = approve(model, validate(model, chain, n_states=30))
    run = simulate_move(chain, joint_move(chain, {"motor": 0.8}, 0.1), approval, frame="knee/parent")
    d = run.metrics.to_dict()
    assert d["units"] == {"motor": "rad"}
    assert math.isfinite(d["settling_time_s"]["motor"])
    assert run.controller_label.endswith("(validated)")
    with pytest.raises(ppm_pin.errors.UnvalidatedModelError):
        simulate_move(chain, joint_move(chain, {"motor": 0.8}, 0.1), model)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-q"]))


def test_the_example_file_is_the_example_five_bar():
    """``ppm_pin.example_file()`` (URDF+, its zero pose turned to the upper working mode) has the
    dynamics of ``description.examples.five_bar()`` (built in Python) at the same poses."""
    from ppm_pin.description import examples
    from ppm_pin.models import ClosedChainModel

    shipped = ppm_pin.load(ppm_pin.example_file("five_bar"))
    built = ClosedChainModel.from_description(examples.five_bar())
    offset = np.array([-2.0, -1.1])  # the file's joint frames are turned by the example's q0
    rng = np.random.default_rng(5)
    x = shipped.reference_coordinates() + rng.uniform(-0.2, 0.2, (20, 2))
    u = rng.uniform(-1.0, 1.0, (20, 2))
    M1, C1 = shipped.dynamics(x, u)
    M2, C2 = built.dynamics(x + offset, u)
    np.testing.assert_allclose(M1, M2, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(C1, C2, rtol=1e-12, atol=1e-14)
    assert "tip" in [f.name for f in shipped.model.frames]
    with pytest.raises(ppm_pin.errors.UnknownNameError, match="five_bar"):
        ppm_pin.example_file("six_bar")


def test_bench_file_times_the_tripod_with_every_row_checked(capsys):
    """``ppm-pin bench FILE`` (the same as ``--model FILE``) on the spatial tripod: each row checked
    first (slides moved by a fraction of the length scale, where the legs still close)."""
    code, data = _cli_json(capsys, ["bench", str(HERE / "tripod.xml"), "--quick", "--no-mujoco"])
    assert code == 0
    rows = [r for r in data["rows"] if "tripod" in r["label"]]
    assert len(rows) == 7 and all(r["status"] == "ok" for r in rows), [
        (r["label"], r.get("reason")) for r in rows
    ]
