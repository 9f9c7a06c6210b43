"""write_urdf: bad paths and bad parameters are typed errors naming the value; a good path round-trips."""

from __future__ import annotations

import os

import pytest

from ppm_pin import Parameters
from ppm_pin.description import read_description
from ppm_pin.errors import ArgumentTypeError, OutputPathError
from ppm_pin.paper.urdf import _urdf_string, write_urdf


@pytest.mark.parametrize("params", ["paper", 1.0, {"l": 0.05}], ids=["text", "number", "dict"])
def test_params_that_are_not_parameters_are_refused(params, tmp_path):
    with pytest.raises(ArgumentTypeError, match=r"params must be None \(Table I\) or a Parameters"):
        write_urdf(tmp_path / "ppm.urdf", params=params)
    assert not (tmp_path / "ppm.urdf").exists()


def test_bad_paths_are_refused_by_name(tmp_path):
    cases = [
        ("", "the empty path"),
        (tmp_path, "is a directory"),
        (tmp_path / "missing" / "ppm.urdf", "does not exist"),
    ]
    (tmp_path / "a_file").write_text("mine")
    cases.append((tmp_path / "a_file" / "ppm.urdf", "is not a directory"))
    for path, words in cases:
        with pytest.raises(OutputPathError, match=words) as caught:
            write_urdf(path)
        assert isinstance(caught.value, OSError)
        if str(path):
            assert str(path) in str(caught.value)
    assert (tmp_path / "a_file").read_text() == "mine"
    for bad in (None, 3, b"ppm.urdf"):
        with pytest.raises(ArgumentTypeError, match="path must be a file path"):
            write_urdf(bad)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_an_unwritable_folder_is_a_typed_error(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(OutputPathError, match="cannot write"):
            write_urdf(folder / "ppm.urdf")
    finally:
        folder.chmod(0o700)


def test_proc_is_a_typed_error():
    if not os.path.isdir("/proc/self"):
        pytest.skip("no /proc")
    with pytest.raises(OutputPathError, match="/proc/self/ppm.urdf"):
        write_urdf("/proc/self/ppm.urdf")


def test_written_file_reads_back_with_the_given_parameters(tmp_path):
    p = Parameters.paper().replace(mp=0.5)
    path = write_urdf(tmp_path / "ppm.urdf", p)
    assert path.read_text() == _urdf_string(p) != _urdf_string()
    desc = read_description(path)
    assert desc.format == "urdf+" and len(desc.closures) >= 1
