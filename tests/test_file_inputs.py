"""Robot files in: every file the project ships or writes loads, and a broken file is a typed error.

Three parts:

* **Every file the project ships or writes** goes through :func:`ppm_pin.load`: the package's
  data files, :func:`ppm_pin.example_file` files, what ``ppm-pin urdf`` writes, what
  :func:`~ppm_pin.paper.urdf.write_urdf` (other parameters) and
  :func:`~ppm_pin.paper.models.mujoco_model.write_mjcf` write. The paper's robot files give the
  dynamics of :class:`~ppm_pin.ReferenceModel` (same parameters) at the same actuator
  coordinates; every file's forward dynamics at its reference state is finite.
* **File entry errors** of ``ClosedChainModel.from_urdf`` / ``from_urdf_string`` and ``load``:
  one named test per case (parametrised where they share a property).
* **Mutated files** (hypothesis): the test mechanisms' files (``tests/mechanisms``, every format)
  with an element dropped or duplicated, a number replaced by NaN/inf/1e300/-1/text, the file
  truncated, or two names swapped. Property: ``load`` returns a model whose forward dynamics at
  its reference state is finite, or raises a :class:`~ppm_pin.errors.PPMError`; never another
  exception, never a crash or a hang (each example under ``faulthandler``'s watchdog). Profile:
  derandomised, :data:`N_MUTATIONS` examples (``HYPOTHESIS_PROFILE=thorough``: 2000). At 100
  examples the suite found the raw ``_chain.Failure`` an overflowing number (``1e300`` in an
  MJCF ``pos``) caused in the reference search; 40 did not.
"""

from __future__ import annotations

import dataclasses
import faulthandler
import os
import re
import shutil
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lxml import etree

import ppm_pin
from ppm_pin import Parameters, ReferenceModel
from ppm_pin.cli import main
from ppm_pin.description.examples import _EXAMPLE_FILES, example_file
from ppm_pin.errors import ArgumentTypeError, DescriptionError, PPMError
from ppm_pin.models import ClosedChainModel
from ppm_pin.paper.models.mujoco_model import write_mjcf
from ppm_pin.paper.urdf import _URDF_DIR, PAPER_URDF, write_urdf

from .test_mechanism_files import MECHANISMS as MECHANISM_NAMES
from .test_mechanism_files import options as mechanism_options

MECHANISMS = Path(__file__).resolve().parent / "mechanisms"
SEED = 20240611
N_STATES = 12
REFERENCE_RTOL = 1e-9  # same tree, inertias and closures: the two routes differ by assembly round-off
THOROUGH = os.environ.get("HYPOTHESIS_PROFILE") == "thorough"
N_MUTATIONS = 2000 if THOROUGH else 100
EXAMPLE_TIME_LIMIT = 20.0  # [s] one mutated file's load and forward dynamics (measured: < 0.5 s)
WATCHDOG = 120.0  # [s] faulthandler dumps every thread's stack and exits the run past this

OTHER_PARAMS = dataclasses.replace(Parameters.paper(), l=0.08, m1=0.9, m2=0.12, r2=0.05, mp=0.05)
PPM_ACTUATED = ["slider1", "slider3"]


# ----------------------------------------------------------------------------- files shipped or written


PACKAGE_DATA = (_URDF_DIR, example_file().parent)
"""The package-data folders of robot files: the paper's robot and the engine's examples."""


def _package_data(folder, name):
    return lambda tmp: (folder / name, {}, Parameters.paper() if name == PAPER_URDF.name else None)


def _example(name):
    return lambda tmp: (example_file(name), {}, None)


def _cli_urdf(tmp):
    path = tmp / "ppm.urdf"
    assert main(["urdf", "-o", str(path)]) == 0
    return path, {}, Parameters.paper()


def _write_urdf_other(tmp):
    return write_urdf(tmp / "other.urdf", OTHER_PARAMS), {}, OTHER_PARAMS


def _write_mjcf(tmp):
    # write_mjcf's file has no <actuator> elements (MuJoCo needs none for the peer model): name them
    return write_mjcf(tmp / "ppm.xml"), {"actuated": PPM_ACTUATED}, Parameters.paper()


SHIPPED_OR_WRITTEN = {
    **{
        f"{folder.parent.name}/data/{p.name}": _package_data(folder, p.name)
        for folder in PACKAGE_DATA
        for p in sorted(folder.iterdir())
        if p.is_file()
    },
    **{f"example_file({name!r})": _example(name) for name in _EXAMPLE_FILES},
    "ppm-pin urdf": _cli_urdf,
    "write_urdf(other parameters)": _write_urdf_other,
    "write_mjcf": _write_mjcf,
}
"""Every robot file the package ships (its data folder, globbed) or writes, and how to load it."""


def test_every_package_data_file_is_in_the_list():
    shipped = {f"{f.parent.name}/data/{p.name}" for f in PACKAGE_DATA for p in f.iterdir() if p.is_file()}
    assert {n.rpartition("/")[2] for n in shipped} >= {PAPER_URDF.name, *_EXAMPLE_FILES.values()}
    assert shipped <= set(SHIPPED_OR_WRITTEN)


@pytest.mark.parametrize("case", list(SHIPPED_OR_WRITTEN))
def test_every_file_the_project_ships_or_writes_loads(case, tmp_path):
    path, kwargs, params = SHIPPED_OR_WRITTEN[case](tmp_path)
    model = ppm_pin.load(path, **kwargs)
    x0 = model.reference_coordinates()
    qdd = model.forward_dynamics(x0, np.zeros(model.nv), np.zeros(model.nv))
    assert qdd.shape == (model.nv,) and np.all(np.isfinite(qdd))
    assert model.closure_error(model.mobility.configuration).max() < 1e-12
    if params is None:
        return
    # The paper's mechanism: the same dynamics as the Pinocchio reference at the same [d1, d3].
    assert model.coordinates == tuple(PPM_ACTUATED)
    reference = ReferenceModel(params)
    rng = np.random.default_rng(SEED)
    lo, hi = np.array(params.actuator_lower), np.array(params.actuator_upper)
    q = rng.uniform(lo, hi, (N_STATES, 2))
    qd = rng.uniform(-0.5, 0.5, (N_STATES, 2))
    F = rng.uniform(-5.0, 5.0, (N_STATES, 2))
    for got, want in (
        (model.mass_matrix(q), reference.mass_matrix(q)),
        (model.bias(q, qd), reference.bias(q, qd)),
        (model.forward_dynamics(q, qd, F), reference.forward_dynamics(q, qd, F)),
    ):
        np.testing.assert_allclose(got, want, rtol=REFERENCE_RTOL, atol=REFERENCE_RTOL * np.max(np.abs(want)))


def test_the_paper_robot_file_finds_a_start_inside_its_limits():
    model = ppm_pin.load(PAPER_URDF)
    d1, d3 = model.reference_coordinates()
    p = Parameters.paper()
    assert p.d1_min <= d1 <= p.d1_max and p.d3_min <= d3 <= p.d3_max
    assert "within the joint limits" in model.reference_report
    # deterministic: the same reference on a second load
    np.testing.assert_array_equal(ppm_pin.load(PAPER_URDF).reference_coordinates(), [d1, d3])


def test_cli_info_reads_the_file_ppm_pin_urdf_wrote(tmp_path, capsys):
    path = tmp_path / "ppm.urdf"
    assert main(["urdf", "-o", str(path)]) == 0
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "independent coordinates: slider1, slider3" in out


# ------------------------------------------------------------------------------------ file entry errors

XML = PAPER_URDF.read_text(encoding="utf-8")
PNG = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(40))
_PREDECESSOR = '<predecessor link="link2">\n      <origin xyz="0.07 0 0" rpy="0 0 0"/>\n    </predecessor>'
_SUCCESSOR = '<successor link="platform">\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n    </successor>'
assert XML.count(_PREDECESSOR) == 1
NO_SIDES = XML.replace(_PREDECESSOR, "").replace(_SUCCESSOR, "", 1)
HUGE_ORIGIN = XML.replace('<origin xyz="0.07 0 0"', '<origin xyz="1e300 0 0"', 1)

BROKEN_TEXTS = {
    "empty": ("", "empty"),
    "whitespace": ("  \n ", "empty"),
    "garbage": ("hello <robot", "not an XML document"),
    "truncated": (XML[: len(XML) // 2], r"not a valid XML .*line \d+"),
    "png bytes": (PNG, "not a valid XML"),
    "not a robot": ("<html><body/></html>", "root element is <html>"),
    "loop without sides": (NO_SIDES, r"loop 'link2_tip_platform' \(line \d+\).*needs a <predecessor"),
    "loop origin 1e300": (HUGE_ORIGIN, r"loop 'link2_tip_platform' \(line \d+\).*1e\+300 m.*at most 1000 m"),
}


@pytest.mark.parametrize("case", list(BROKEN_TEXTS))
def test_from_urdf_string_on_broken_text_is_a_description_error(case):
    text, match = BROKEN_TEXTS[case]
    with pytest.raises(DescriptionError, match=match):
        ClosedChainModel.from_urdf_string(text)


@pytest.mark.parametrize("case", list(BROKEN_TEXTS))
def test_from_urdf_and_load_on_a_broken_file_name_the_file(case, tmp_path):
    text, match = BROKEN_TEXTS[case]
    if case == "garbage":
        match = "not a valid XML"  # read from a file: the parser's message
    path = tmp_path / "robot.urdf"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    for entry in (ClosedChainModel.from_urdf, ppm_pin.load):
        with pytest.raises(DescriptionError, match=match) as info:
            entry(path)
        assert str(path) in str(info.value)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: ClosedChainModel.from_urdf(None), "from_urdf takes the path of a URDF file"),
        (lambda: ClosedChainModel.from_urdf(3.5), "got float 3.5"),
        (lambda: ClosedChainModel.from_urdf_string(None), "from_urdf_string takes the URDF text"),
        (lambda: ClosedChainModel.from_urdf_string(["<robot/>"]), "got list"),
    ],
    ids=["from_urdf(None)", "from_urdf(3.5)", "from_urdf_string(None)", "from_urdf_string(list)"],
)
def test_a_source_of_the_wrong_type_is_an_argument_type_error(call, match):
    with pytest.raises(ArgumentTypeError, match=match):
        call()


def test_from_urdf_on_a_directory_says_it_is_a_directory(tmp_path):
    (tmp_path / "robot.urdf").write_text(XML)
    with pytest.raises(DescriptionError, match=r"is a directory, not a robot file.*\['robot.urdf'\]"):
        ClosedChainModel.from_urdf(tmp_path)


def test_from_urdf_on_a_missing_file_says_it_does_not_exist(tmp_path):
    with pytest.raises(DescriptionError, match="does not exist"):
        ClosedChainModel.from_urdf(tmp_path / "nope.urdf")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"closures": [1]}, r"closures\[0\] must be a LoopClosure, got int 1"),
        ({"closures": 1}, "closures must be a list of LoopClosure objects"),
        ({"actuated_joints": "slider1"}, "actuated_joints must be a list of joint names, got 'slider1'"),
        ({"actuated_joints": [1]}, r"actuated_joints must be joint names \(str\), got int 1"),
        ({"q_reference": [np.nan] * 6}, r"q_reference holds NaN or inf at indices \[0, 1, 2, 3, 4, 5\]"),
        ({"q_reference": "abc"}, "q_reference must be real numbers"),
        ({"q_reference": [0.0] * 5}, r"q_reference must have shape \(6,\)"),
    ],
    ids=[
        "closures=[1]",
        "closures=1",
        "actuated=str",
        "actuated=[1]",
        "q_reference NaN",
        "q_reference str",
        "q_reference shape",
    ],
)
def test_bad_arguments_of_from_urdf_are_description_errors_naming_them(kwargs, match):
    with pytest.raises(DescriptionError, match=match):
        ClosedChainModel.from_urdf(PAPER_URDF, **kwargs)


def test_load_with_a_nan_q_reference_is_a_description_error():
    with pytest.raises(DescriptionError, match="q_reference holds NaN or inf"):
        ppm_pin.load(PAPER_URDF, q_reference=[np.nan] * 6)


def test_a_urdf_plus_loop_type_without_predecessor_and_successor_says_what_it_needs():
    with pytest.raises(
        DescriptionError, match="a URDF\\+ loop needs a <predecessor link=...> and a <successor"
    ) as info:
        ClosedChainModel.from_urdf_string(NO_SIDES)
    assert "is not supported" not in str(info.value)


def test_from_urdf_reads_mimic_couplings_and_warns_of_joint_dynamics(caplog):
    xml = XML.replace(
        '<limit effort="1000.0" velocity="100.0" lower="0.0595" upper="0.0995"/>',
        '<limit effort="1000.0" velocity="100.0" lower="0.0595" upper="0.0995"/><dynamics damping="0.3"/>',
        1,
    )
    model = ClosedChainModel.from_urdf_string(xml)
    assert model.joint_dynamics == {}
    assert "slider1" in caplog.text and "not applied by ClosedChainModel.from_urdf" in caplog.text


OVERFLOWS = {
    "MJCF body pos": (
        "tripod.xml",
        '<body name="housing_1" pos="6.123233995736766e-18 0.1 0.0">',
        "6.123233995736766e-18",
    ),
    "MJCF site pos": ("tripod.xml", '<site name="ball_2_b" pos="-0.05196152422706632 -0.09 0.0"/>', "-0.09"),
    "URDF joint origin": (
        "fivebar_urdfplus.urdf",
        '<origin xyz="0.1 0 0" rpy="0 0 0"/><parent link="base"/>',
        "0.1",
    ),
}


@pytest.mark.parametrize("case", list(OVERFLOWS))
def test_a_number_that_overflows_the_closure_arithmetic_is_a_typed_error(case, tmp_path):
    # 1e300 in a tree placement: the reference search's damped Newton overflowed (a raw _chain.Failure)
    name, line, number = OVERFLOWS[case]
    text = (MECHANISMS / name).read_text(encoding="utf-8")
    assert text.count(line) == 1
    path = tmp_path / name
    path.write_text(text.replace(line, line.replace(number, "1e300", 1)), encoding="utf-8")
    with pytest.raises(PPMError), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = ppm_pin.load(path)
        model.forward_dynamics(model.reference_coordinates(), np.zeros(model.nv), np.zeros(model.nv))


# ------------------------------------------------------------------------------------- mutated files


def _sources() -> list[Path]:
    """The test mechanisms' files: URDF+, onshape URDF, MJCF, SDFormat, each YAML folder's two files."""
    out = (
        sorted(MECHANISMS.glob("*.urdf"))
        + sorted(MECHANISMS.glob("*.xml"))
        + sorted(MECHANISMS.glob("*.sdf"))
    )
    for folder in sorted(p for p in MECHANISMS.iterdir() if p.is_dir() and p.name.endswith("_yaml")):
        out += [folder / "robot.urdf", folder / "robot.yaml"]
    return out


SOURCES = _sources()
SPECIAL_NUMBERS = ["nan", "NaN", "inf", "-inf", "1e300", "-1e300", "-1", "0", "1e-300", "abc", ""]
NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")
NAME = re.compile(r'(?:name|link|joint|site\d?|body\d?)="([^"]+)"')


def _mutate_xml(text: str, draw) -> str:
    root = etree.fromstring(text.encode())
    elements = [e for e in root.iter() if isinstance(e.tag, str) and e is not root]
    victim = elements[draw(st.integers(0, len(elements) - 1))]
    if draw(st.booleans()):
        victim.getparent().remove(victim)
    else:
        victim.addnext(etree.fromstring(etree.tostring(victim)))
    return etree.tostring(root, encoding="unicode")


@st.composite
def mutated_files(draw):
    """``(source file, mutated text, what was done)``."""
    source = draw(st.sampled_from(SOURCES))
    text = source.read_text(encoding="utf-8")
    kind = draw(st.sampled_from(["element", "number", "truncate", "names"]))
    if kind == "element" and source.suffix != ".yaml":
        return source, _mutate_xml(text, draw), kind
    if kind in ("element", "number"):
        numbers = list(NUMBER.finditer(text))
        m = numbers[draw(st.integers(0, len(numbers) - 1))]
        value = draw(st.sampled_from(SPECIAL_NUMBERS))
        return source, text[: m.start()] + value + text[m.end() :], f"number {m.group()} -> {value!r}"
    if kind == "truncate":
        cut = draw(st.integers(0, len(text) - 1))
        return source, text[:cut], f"truncated at {cut}"
    names = sorted({m.group(1) for m in NAME.finditer(text)} | set(re.findall(r"'(\w+)'", text)))
    a, b = draw(st.sampled_from(names)), draw(st.sampled_from(names))
    swapped = re.sub(rf"\b({re.escape(a)}|{re.escape(b)})\b", lambda m: b if m.group(1) == a else a, text)
    return source, swapped, f"names {a} <-> {b}"


def _load_options(source: Path) -> dict:
    """What :mod:`tests.test_mechanism_files` passes to ``load`` for the file (none for extra files)."""
    if source.parent != MECHANISMS:
        name, fmt = source.parent.name.removesuffix("_yaml"), "urdf+yaml"
    elif source.suffix == ".xml":
        name, fmt = source.stem, "mjcf"
    elif source.suffix == ".sdf":
        return {}
    else:
        name, _, kind = source.stem.rpartition("_")
        fmt = {"urdfplus": "urdf+", "onshape": "onshape"}[kind]
    return mechanism_options(name, fmt) if name in MECHANISM_NAMES else {}


@settings(
    max_examples=N_MUTATIONS,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(mutated_files())
def test_a_mutated_robot_file_loads_or_is_a_typed_error(tmp_path, mutation):
    source, text, what = mutation
    folder = tmp_path / f"m{time.monotonic_ns()}"
    if source.parent != MECHANISMS:  # a YAML folder: both files, one of them mutated
        shutil.copytree(source.parent, folder)
    else:
        folder.mkdir()
    path = folder / source.name
    path.write_text(text, encoding="utf-8")
    target = folder / "robot.urdf" if source.suffix == ".yaml" else path
    start = time.perf_counter()
    faulthandler.dump_traceback_later(WATCHDOG, exit=True)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # kept-as-given inertias warn; the property is about errors
            model = ppm_pin.load(target, **_load_options(source))
            x0 = model.reference_coordinates()
            qdd = model.forward_dynamics(x0, np.zeros(model.nv), np.zeros(model.nv))
    except PPMError:
        return
    except Exception as exc:  # noqa: BLE001 - the property: nothing but a PPMError
        raise AssertionError(f"{source.name} ({what}): {type(exc).__name__}: {exc}") from exc
    finally:
        faulthandler.cancel_dump_traceback_later()
        assert time.perf_counter() - start < EXAMPLE_TIME_LIMIT, f"{source.name} ({what}) took too long"
    assert np.all(np.isfinite(qdd)), f"{source.name} ({what}): forward dynamics {qdd} at the reference"
