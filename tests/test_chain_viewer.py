"""The meshcat view of any loaded file: its visual geometry (or a skeleton) and a marker on each side of
every loop closure, for every test mechanism in every format (one meshcat server for the module)."""

from __future__ import annotations

import base64
import contextlib
import io
import re

import numpy as np
import pytest
import umsgpack

import ppm_pin.models.loader
from ppm_pin.description import read_description
from ppm_pin.errors import InputShapeError
from ppm_pin.viewer import ChainViewer, view_file

from .test_mechanism_files import CASES, options, path_of, states

MARKER_ATOL = 1e-9  # [m]: both markers of a closed loop are posed by Pinocchio at one point


def _commands(html: str) -> list[dict]:
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def _marker_gaps(view, full) -> list[float]:
    """Distance [m] between the two markers of each closure, as the scene places them."""
    T = view.placements(full)
    return [float(np.linalg.norm(T[a][:3, 3] - T[b][:3, 3])) for a, b in view.marker_names]


@pytest.fixture(scope="module")
def server():
    meshcat = pytest.importorskip("meshcat")
    from ppm_pin.viewer.base import _ServerProcess

    proc = _ServerProcess()
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            vis = meshcat.Visualizer(zmq_url=proc.zmq_url)
        yield vis
    finally:
        vis.window.zmq_socket.close(linger=0)
        proc.stop()


@pytest.mark.parametrize("name, fmt", CASES)
def test_every_file_gets_a_scene_with_both_markers_of_each_closure_together(server, name, fmt):
    opts = options(name, fmt)
    actuated = opts.pop("actuated", None)
    desc = read_description(path_of(name, fmt), **opts)
    model = ppm_pin.models.loader.model_from_description(desc, actuated=actuated)
    server.delete()
    view = ChainViewer(model, desc.visual_model, viewer=server)
    names = [obj.name for obj in view.visual_model.geometryObjects]
    assert len(names) > 2 * len(model.closures)  # the file's geometry is drawn too
    assert not view.skeleton
    for xi in states(model, n=3, seed=11)[0]:
        full = view.display(xi)
        assert max(view.closure_gaps(full).values()) < MARKER_ATOL
        assert max(_marker_gaps(view, full)) < MARKER_ATOL
    # An unclosed tree configuration shows the markers apart.
    opened = full.copy()
    opened[model.model.joints[model.model.getJointId(model.actuated_joints[0])].idx_q] += 0.2
    assert max(view.closure_gaps(opened).values()) > 1e-3
    np.testing.assert_allclose(
        _marker_gaps(view, opened), list(view.closure_gaps(opened).values()), atol=1e-12
    )
    paths = {cmd.get("path") for cmd in _commands(view.static_html())}
    for c in model.closures:
        for side in ("parent", "child"):
            assert f"/meshcat/chain/visuals/closure/{c.name}/{side}" in paths
    view.close()  # a borrowed viewer stays open
    assert not view.closed or server.window.zmq_socket is not None


def test_a_model_without_visual_geometry_is_drawn_as_a_skeleton(server):
    model = ppm_pin.load(path_of("ballrod", "mjcf"))
    server.delete()
    with ChainViewer(model, None, viewer=server) as view:
        assert view.skeleton
        names = [obj.name for obj in view.visual_model.geometryObjects]
        assert sum(n.endswith("/joint") for n in names) == model.model.njoints - 1
        assert any(n.startswith("skeleton/") and "rod" in n for n in names)
        assert max(view.closure_gaps().values()) < MARKER_ATOL
        with pytest.raises(InputShapeError, match=r"shape \(2,\)"):
            view.display([0.1])


def test_view_file_reads_and_shows_any_format(server):
    server.delete()
    with view_file(path_of("leg", "urdf+"), viewer=server, floating_base=True) as view:
        assert view.model.floating_base == "root_joint"
        assert max(view.closure_gaps().values()) < MARKER_ATOL
        assert np.all(np.isfinite(view.scene_offset))


def test_cli_info_and_view_take_any_file(tmp_path, capsys):
    from ppm_pin.cli import main

    assert main(["info", str(path_of("ballrod", "mjcf"))]) == 0
    out = capsys.readouterr().out
    assert "closure 'rod_end': point (3 equations)" in out
    assert "mobility 2" in out and "idle (unactuated): ball_x" in out
    assert main(["info", str(path_of("leg", "urdf+")), "--floating-base"]) == 0
    assert "floating base: root_joint" in capsys.readouterr().out
    assert main(["info", str(path_of("fourbar", "onshape")), "--actuated", "crank_joint"]) == 0
    page = tmp_path / "delta.html"
    assert main(["view", str(path_of("delta", "mjcf")), "--export", str(page)]) == 0
    assert page.stat().st_size > 10_000


def test_an_exported_file_scene_renders_in_a_browser(tmp_path):
    from .browser import find_chromium, load_rgb, screenshot

    if find_chromium() is None:
        pytest.skip("no Chromium found (see tests/test_viewer_browser.py)")
    with view_file(path_of("fourbar", "urdf+")) as view:
        page = view.export_html(tmp_path / "fourbar.html")
    rgb = load_rgb(screenshot(page.resolve().as_uri(), tmp_path / "fourbar.png")).astype(int)
    # The bars are orange-free grey boxes and the markers red/white on a grey-gradient background:
    # count strongly red pixels (the parent-side marker) and pixels far from the background.
    red = (rgb[..., 0] > 150) & (rgb[..., 1] < 90) & (rgb[..., 2] < 90)
    assert red.sum() > 20
    background = np.median(rgb.reshape(-1, 3), axis=0)
    assert (np.abs(rgb - background).sum(axis=-1) > 60).sum() > 500
