"""``validate`` and ``validate --reference``: a user's closed form of any loaded mechanism.

Mechanisms written for these tests (tests/chain_closed_forms.py): a 1-DoF four-bar, a 3-DoF
planar six-bar with one loop, the four-bar on a free-flying trunk (7 velocity coordinates, 8
position coordinates with a quaternion). Their closed forms are derived by hand (closed-form loop,
Jourdain / Kirchhoff equations), independent of Pinocchio's tree and numerical closure; each passes,
and each planted error is found in the entries it is in, and only there. The example mechanisms
of ``ppm_pin.description.examples`` (idle spin, coupling, weld, floating leg) are validated through
the compiled kernel against the Python path, with one entry perturbed on purpose.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import ppm_pin
from ppm_pin.cli import main
from ppm_pin.description.examples import EXAMPLES
from ppm_pin.errors import ArgumentTypeError, UnvalidatedModelError, ValidationError
from ppm_pin.models import ClosedChainModel
from ppm_pin.validation import approve, compare, validate
from ppm_pin.validation.statistics import _entry_scales, _entry_units, entry_names, entry_values

from . import chain_closed_forms as cf

HELPER = Path(cf.__file__)
N_STATES = 160
SEED = 5
AGREE = 1e-10  # two exact routes: round-off of the closure solve and of the hand-derived kinematics
TOL = 1e-8  # the verdict's tolerance (the default)


def _file(tmp_path: Path, mech, floating=False) -> Path:
    path = tmp_path / f"{mech.name}{'_floating' if floating else ''}.urdf"
    path.write_text(mech.urdf(floating))
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("chains")
    return {
        "four_bar": _file(folder, cf.four_bar()),
        "six_bar": _file(folder, cf.six_bar()),
        "floating": _file(folder, cf.four_bar(), floating=True),
    }


@pytest.fixture(scope="module")
def chains(files):
    return {
        "four_bar": ppm_pin.load(files["four_bar"]),
        "six_bar": ppm_pin.load(files["six_bar"]),
        "floating": ppm_pin.load(files["floating"], floating_base=True),
    }


def test_entry_names_units_and_scales_scale_to_n():
    assert entry_names(1) == ("M11", "C1")
    assert entry_names(3)[:4] == ("M11", "M12", "M13", "M21") and entry_names(3)[-1] == "C3"
    assert len(entry_names(12)) == 156 and entry_names(12)[11] == "M1,12"
    units = _entry_units([True, False])
    assert (units["M11"], units["M12"], units["M22"], units["C1"], units["C2"]) == (
        "kg",
        "kg m",
        "kg m^2",
        "N",
        "N m",
    )
    # an entry zero by structure, holding round-off only: judged against its row and column
    rng = np.random.default_rng(SEED)
    M = np.zeros((50, 2, 2))
    M[:, 0, 0], M[:, 1, 1] = 4.0 + rng.uniform(0, 1, 50), 9.0
    M[:, 0, 1] = M[:, 1, 0] = 1e-17 * rng.normal(size=50)
    scales = _entry_scales(entry_values(M, rng.normal(size=(50, 2))))
    assert scales["M12"] == pytest.approx(1e-4 * np.sqrt(np.sqrt(np.mean(M[:, 0, 0] ** 2)) * 9.0))
    assert scales["M11"] == pytest.approx(np.sqrt(np.mean(M[:, 0, 0] ** 2)))


@pytest.mark.parametrize(
    "key, make, nx, nu",
    [
        ("four_bar", lambda: cf.PlanarClosedForm(cf.four_bar()), 1, 1),
        ("six_bar", lambda: cf.PlanarClosedForm(cf.six_bar()), 3, 3),
        ("floating", lambda: cf.FloatingClosedForm(), 8, 7),
    ],
)
def test_a_correct_closed_form_passes(chains, key, make, nx, nu):
    chain = chains[key]
    assert (chain.nq, chain.nv) == (nx, nu)
    model = make()
    report = validate(model, chain, n_states=N_STATES, seed=SEED)
    assert report.passed and report.failed_entries == ()
    assert len(report.entries) == nu * nu + nu
    assert max(s.max_rel for s in report.entries.values()) < AGREE
    assert report.motion.a_max_abs < AGREE * 1e3
    assert len(report.sample.q) == N_STATES and report.sample.q.shape == (N_STATES, nx)
    assert np.abs(report.sample.v).max() > 0.1  # nonzero velocities
    approval = approve(model, report)
    assert approval.model is model and not approval.overridden
    assert report.failed_checks == () and report.findings == ()


def test_the_floating_base_is_sampled_on_its_lie_group(chains):
    chain = chains["floating"]
    report = validate(cf.FloatingClosedForm(), chain, n_states=40, seed=SEED)
    x = report.sample.q
    np.testing.assert_allclose(np.linalg.norm(x[:, 3:7], axis=1), 1.0, atol=1e-14)
    assert np.ptp(x[:, :3], axis=0).min() > 0.01 and np.ptp(x[:, 3:6], axis=0).min() > 0.01
    assert report.coordinates[:6] == tuple(f"root_joint.{s}" for s in ("vx", "vy", "vz", "wx", "wy", "wz"))
    assert report.position_coordinates[3:7] == tuple(f"root_joint.{s}" for s in ("qx", "qy", "qz", "qw"))
    assert report.entries["M44"].unit == "kg m^2" and report.entries["M14"].unit == "kg m"
    assert report.entries["C1"].unit == "N" and report.entries["C7"].unit == "N m"
    assert report.entry_label("M17") == "M17 (root_joint.vx, crank_joint)"


@pytest.mark.parametrize(
    "key, make, failed",
    [
        # the coupler's rotational inertia left out of C (kept in M): C1 only
        ("four_bar", lambda: cf.PlanarClosedForm(cf.four_bar(), drop=("rotation_in_C", "coupler")), ("C1",)),
        # M13 transcribed at half its value, M31 right: that entry only
        ("six_bar", lambda: cf.PlanarClosedForm(cf.six_bar(), drop=("M", 0, 2, 0.5)), ("M13",)),
        # v x p_v left out of the trunk's angular equations: those three rows of C only
        ("floating", lambda: cf.FloatingClosedForm(drop="v x p_v"), ("C4", "C5", "C6")),
    ],
)
def test_a_planted_error_is_found_in_its_entries(chains, key, make, failed):
    model = make()
    report = validate(model, chains[key], n_states=N_STATES, seed=SEED)
    assert not report.passed and report.failed_entries == failed
    for e in failed:
        assert report.entries[e].max_rel > 1e3 * TOL  # far outside, not a borderline call
    assert max(s.max_rel for e, s in report.entries.items() if e not in failed) < AGREE
    assert report.motion.a_max_abs > 1e-6
    assert f"failing entries ({len(failed)} of" in report.summary()
    with pytest.raises(UnvalidatedModelError, match="failed validation"):
        approve(model, report)


def test_the_worst_state_is_where_the_error_is_largest(chains):
    chain = chains["six_bar"]
    model = cf.PlanarClosedForm(cf.six_bar(), drop=("M", 0, 2, 0.5))
    report = validate(model, chain, n_states=N_STATES, seed=SEED)
    s = report.entries["M13"]
    M_ref = chain.mass_matrix(np.array(s.worst_q))
    np.testing.assert_allclose(0.5 * abs(M_ref[0, 2]), s.max_abs, rtol=1e-9)
    # and no sampled state has a larger M13 error
    M_all = chain.mass_matrix(report.sample.q)
    assert np.max(0.5 * np.abs(M_all[:, 0, 2])) == pytest.approx(s.max_abs, rel=1e-9)


class _Perturbed:
    """A model that is the chain itself through another path, with one entry offset on purpose."""

    def __init__(self, chain, entry=None, offset=0.0):
        self.chain, self.entry, self.offset = chain, entry, offset
        self.name = f"python path{'' if entry is None else f', {entry} offset'}"

    def dynamics(self, x, u):
        M, C = self.chain.dynamics(x, u)
        M, C = np.array(M), np.array(C)
        if self.entry is not None:
            n = C.shape[-1]
            k = entry_names(n).index(self.entry)
            target = M[..., k // n, k % n] if k < n * n else C[..., k - n * n]
            target += self.offset * max(1.0, float(np.sqrt(np.mean(target**2))))
        return M, C

    def mass_matrix(self, x):
        return self.dynamics(x, np.zeros(np.shape(x)[:-1] + (self.chain.nv,)))[0]

    def bias(self, x, u):
        return self.dynamics(x, u)[1]


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_every_example_mechanism_validates_and_a_perturbed_entry_is_named(name):
    desc = EXAMPLES[name]()
    reference = ClosedChainModel.from_description(desc)
    other = ClosedChainModel.from_description(desc)
    # a second model of the same file: its own evaluator, the same numbers
    good = validate(_Perturbed(other), reference, n_states=48, seed=SEED)
    assert good.passed, good.summary()
    n = reference.nv
    last = entry_names(n)[n * n - 1]  # the last diagonal entry of M: an idle or a root coordinate too
    bad = validate(_Perturbed(other, last, 1e-5), reference, n_states=48, seed=SEED)
    assert bad.failed_entries == (last,), bad.summary()


def test_validate_refuses_bad_arguments(chains):
    chain = chains["six_bar"]
    with pytest.raises(ArgumentTypeError, match=r"validate\(\)"):
        validate(None, chain)
    with pytest.raises(ArgumentTypeError, match="needs a loaded mechanism"):
        validate(cf.PlanarClosedForm(cf.six_bar()), cf.PlanarClosedForm(cf.six_bar()))
    swapped = cf.PlanarClosedForm(cf.six_bar())
    swapped.coordinates = ("j2", "j1", "j5")
    with pytest.raises(ArgumentTypeError, match=r"coordinates \['j2', 'j1', 'j5'\] do not match"):
        validate(swapped, chain, n_states=8)

    class OneCoordinate:  # a model of another mechanism: M (N, 1, 1), C (N, 1)
        def dynamics(self, q, qd):
            return np.ones((len(q), 1, 1)), np.zeros((len(q), 1))

        mass_matrix = bias = dynamics

    with pytest.raises(ValidationError, match=r"expected \(8, 3, 3\) and \(8, 3\)"):
        validate(OneCoordinate(), chain, n_states=8)
    from ppm_pin.errors import InputShapeError

    with pytest.raises(InputShapeError, match="nq = 8 and nv = 7"):
        compare(cf.FloatingClosedForm(), chains["floating"], np.zeros((2, 7)), np.zeros((2, 7)))


# ------------------------------------------------------------------------------------------- CLI
def _one_line_error(capsys, *fragments):
    err = capsys.readouterr().err.strip().splitlines()
    assert err and "error:" in err[-1] and err[-1].startswith("ppm-pin"), err
    for f in fragments:
        assert f in err[-1], (f, err[-1])


def test_cli_validates_a_three_coordinate_mechanism_end_to_end(files, tmp_path, capsys):
    reference = str(files["six_bar"])
    argv = ["validate", "-q", "--reference", reference, "--n-states", "96", "--seed", "2"]
    assert main([*argv, "--model", f"{HELPER}:six_bar_model", "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["passed"] and data["coordinates"] == ["j1", "j2", "j5"] and data["nv"] == 3
    assert sorted(data["entries"]) == sorted(entry_names(3)) and data["failed_entries"] == []
    assert data["report"]["schema"] == "ppm_pin.chain_validation_report/3"
    assert data["failed_checks"] == [] and data["findings"] == []
    assert max(e["max_rel"] for e in data["entries"].values()) < AGREE

    out = tmp_path / "out"
    assert main([*argv, "--model", f"{HELPER}:six_bar_with_a_slip", "--output", str(out)]) == 1
    text = capsys.readouterr().out
    assert "FAILED" in text and "failing entries (1 of 12): M13" in text
    (row,) = [line for line in text.splitlines() if line.startswith("M13 ")]
    assert row.split()[1:4] == ["j1,", "j5", "kg"] and row.endswith("NO")
    md = (out / "validation_my-six-bar-m13-halved.md").read_text()
    assert "| M13 | j1, j5 | kg m^2 |" in md and "**no**" in md
    assert "| symmetry | **no** |" in md and "## Findings" in md and "M13 (j1, j5)" in md
    assert "Coordinates (3): `j1` [rad], `j2` [rad], `j5` [rad]" in md
    saved = json.loads((out / "validation_my-six-bar-m13-halved.json").read_text())
    assert saved["failed_entries"] == ["M13"] and not saved["passed"]
    assert (out / "validation_my-six-bar-m13-halved_entries.png").stat().st_size > 10_000
    # the files it wrote are its own: a second run overwrites them; a foreign file is kept
    assert main([*argv, "--model", f"{HELPER}:six_bar_with_a_slip", "--output", str(out)]) == 1
    capsys.readouterr()
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "validation_my-six-bar.md").write_text("my notes")
    assert main([*argv, "--model", f"{HELPER}:six_bar_model", "--output", str(foreign)]) == 2
    _one_line_error(capsys, "validation_my-six-bar.md", "--force")
    assert (foreign / "validation_my-six-bar.md").read_text() == "my notes"


def test_cli_on_a_floating_base(files, capsys):
    argv = ["validate", "-q", "--reference", str(files["floating"]), "--floating-base", "--n-states", "48"]
    spec = f"{HELPER}:FloatingClosedForm"
    assert main([*argv, "--model", spec, "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["passed"] and (data["nq"], data["nv"]) == (8, 7)
    assert data["coordinates"] == ["root_joint", "crank_joint"]
    assert data["velocity_coordinates"][:3] == ["root_joint.vx", "root_joint.vy", "root_joint.vz"]


def test_entry_figure_labels_scale_with_n(chains):
    from ppm_pin.reports.chain_validation_report import _chain_entry_figure

    report = validate(cf.FloatingClosedForm(drop="v x p_v"), chains["floating"], n_states=24, seed=SEED)
    fig = _chain_entry_figure(report)
    axM, axC = fig.axes[:2]
    assert [t.get_text() for t in axM.get_yticklabels()] == list(report.coordinates)
    assert [t.get_text() for t in axM.get_xticklabels()] == list(report.coordinates)
    assert axM.images[0].get_array().shape == (7, 7) and axC.images[0].get_array().shape == (7, 1)
