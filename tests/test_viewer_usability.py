"""What a viewer user needs: a legend with a true scale bar, the base origin in view, a notebook
path with no server, an explicit host/port, and Ctrl-C that always ends the viewer cleanly."""

from __future__ import annotations

import html
import io
import logging
import os
import selectors
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from ppm_pin.errors import ViewerError
from ppm_pin.paper.viewer import (
    _ASSUMED_ASPECT,
    _CAMERA_FOV_DEG,
    _LEGEND_PX_PER_M,
    _LEGEND_SIZE,
    _SCALE_BAR_LENGTH,
    MechanismViewer,
    _legend_image,
)

SCALE_BAR_PX_TOL = 3  # [px] the bar's drawn length vs SCALE_BAR_LENGTH at the texture's resolution
START_TIMEOUT = 60.0  # [s] a loaded machine starts the CLI viewer slowly
EXIT_TIMEOUT = 15.0  # [s] from SIGINT to the process gone
SIGINT_DELAYS = (0.05, 0.4, 0.9, 1.5)  # [s] after the imports: inside the viewer's start-up
SERVER_GONE_TIMEOUT = 10.0  # [s]
_START_SCRIPT = """
import sys
from ppm_pin.paper.viewer import MechanismViewer
print("imported", flush=True)
try:
    view = MechanismViewer()
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(130)
print("started", flush=True)
view.close()
"""


@pytest.fixture(scope="module")
def view(params):
    with MechanismViewer(params) as v:
        yield v


def test_legend_scale_bar_is_its_length_at_the_card_scale():
    from matplotlib.image import imread

    rgb = imread(io.BytesIO(_legend_image()))[..., :3]
    assert rgb.shape[1] == pytest.approx(_LEGEND_SIZE[0] * _LEGEND_PX_PER_M, abs=1)
    black = np.all(rgb < 0.1, axis=-1)
    # The bar is the longest horizontal run of black pixels in the right-hand column.
    right = black[:, int(0.6 * rgb.shape[1]) :]
    longest = 0
    for row in right:
        edges = np.flatnonzero(np.diff(np.concatenate([[0], row.astype(int), [0]])))
        runs = edges[1::2] - edges[::2]
        longest = max(longest, int(runs.max()) if runs.size else 0)
    assert longest == pytest.approx(_SCALE_BAR_LENGTH * _LEGEND_PX_PER_M, abs=SCALE_BAR_PX_TOL)


def _in_view(view, xy) -> bool:
    """Is world point xy [m] (plane of motion) inside the default camera's view at aspect 4:3?"""
    rel = np.asarray(xy) - view.scene_offset[:2]
    half_tan = np.tan(np.radians(0.5 * _CAMERA_FOV_DEG))
    return bool(
        abs(rel[1]) <= half_tan * view.camera_distance
        and abs(rel[0]) <= half_tan * _ASSUMED_ASPECT * view.camera_distance
    )


def test_base_origin_workspace_and_legend_are_in_the_default_view(view, params):
    from ppm_pin.paper.viewer import _workspace_outline

    assert _in_view(view, [0.0, 0.0])  # the base triad at O
    for point in _workspace_outline(params):
        assert _in_view(view, point)
    half_w, half_h = 0.5 * np.array(_LEGEND_SIZE)
    for corner in ([-half_w, -half_h], [half_w, half_h]):
        assert _in_view(view, view.legend_centre + corner)


def test_workspace_outline_is_a_band_in_a_colour_apart_from_the_platform(view):
    from ppm_pin.paper.viewer import _COLOURS, _WORKSPACE_BAND, _workspace_band, _workspace_outline

    outline_pts = _workspace_outline(view.params)
    vertices, faces = _workspace_band(outline_pts, _WORKSPACE_BAND, 0.0)
    n = len(outline_pts)
    widths = np.linalg.norm(vertices[n:, :2] - vertices[:n, :2], axis=1)
    np.testing.assert_allclose(widths, _WORKSPACE_BAND, rtol=1e-12)
    np.testing.assert_allclose(0.5 * (vertices[n:, :2] + vertices[:n, :2]), outline_pts, atol=1e-15)
    assert faces.shape == (2 * n, 3)
    platform, outline = np.array(_COLOURS["platform"][:3]), np.array(_COLOURS["workspace"][:3])
    assert np.linalg.norm(platform - outline) > 0.5  # was a dark green on the green platform


def test_notebook_repr_inlines_the_self_contained_page(view):
    cell = view._repr_html_()
    assert cell.startswith("<iframe srcdoc=")
    inner = html.unescape(cell.split('srcdoc="', 1)[1].split('" style=', 1)[0])
    assert inner == view.static_html()
    assert "127.0.0.1" not in cell.split("srcdoc", 1)[0]  # no link back to this machine's server
    pytest.importorskip("IPython")
    assert view.jupyter_cell().data == cell
    with pytest.raises(ViewerError, match="height"):
        view.jupyter_cell(height="tall")


def test_host_and_port_are_checked_and_a_network_host_is_warned_about(params, caplog):
    with pytest.raises(ViewerError, match="port must be None"):
        MechanismViewer(params, port=70000)
    with pytest.raises(ViewerError, match="host must be"):
        MechanismViewer(params, host="")
    with caplog.at_level(logging.WARNING, logger="ppm_pin.paper.viewer"):
        with MechanismViewer(params, host="0.0.0.0", legend=False) as v:
            assert v.url.startswith("http://0.0.0.0:")
    assert any("no authentication" in r.getMessage() for r in caplog.records)


def test_an_explicit_port_is_used(params):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with MechanismViewer(params, port=port, legend=False) as v:
        assert v.url == f"http://127.0.0.1:{port}/static/"


def _start_cli_view(tmp_path, *, ignore_sigint: bool = False) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1", MPLBACKEND="Agg")

    def child_setup():
        os.setpgrp()
        if ignore_sigint:  # what a shell does to a job it puts in the background of a script
            signal.signal(signal.SIGINT, signal.SIG_IGN)

    return subprocess.Popen(
        [sys.executable, "-m", "ppm_pin.cli", "view"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=tmp_path,
        env=env,
        preexec_fn=child_setup,
    )


def _wait_line(proc: subprocess.Popen, text: str, timeout: float) -> str:
    """Everything the process wrote to stdout until ``text`` appears (or it closes, or ``timeout``).

    Reads the pipe's file descriptor itself: a buffered ``readline`` can take two lines from the
    pipe at once and keep the second in its buffer, where the selector never sees it.
    """
    fd = proc.stdout.fileno()
    sel = selectors.DefaultSelector()
    sel.register(fd, selectors.EVENT_READ)
    seen = ""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and text not in seen:
        if sel.select(timeout=0.5):
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            seen += chunk.decode()
    return seen


def _finish(proc: subprocess.Popen) -> tuple[int, str]:
    try:
        _, err = proc.communicate(timeout=EXIT_TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail("the viewer did not stop on SIGINT")
    return proc.returncode, err.decode()


def _servers_of(pid: int) -> list[int]:
    """Pids of meshcat servers started for process ``pid`` (they carry ``--parent-pid pid``)."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/cmdline", "rb") as f:
                    args = f.read().split(b"\0")
            except OSError:
                continue
            if any(a.endswith(b"_server.py") for a in args) and str(pid).encode() in args:
                found.append(int(entry))
    return found


@pytest.mark.slow
@pytest.mark.parametrize("delay", SIGINT_DELAYS)
def test_sigint_during_viewer_start_up_stops_it_and_leaves_no_server(tmp_path, delay):
    proc = subprocess.Popen(
        [sys.executable, "-c", _START_SCRIPT],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=tmp_path,
        env=dict(os.environ, MPLBACKEND="Agg"),
        start_new_session=True,
    )
    assert "imported" in _wait_line(proc, "imported", START_TIMEOUT)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    try:
        out, err_bytes = proc.communicate(timeout=EXIT_TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail("the viewer did not stop on SIGINT")
    code, err = proc.returncode, err_bytes.decode()
    assert "Traceback" not in err, err
    # 130: interrupted in the start-up; 0: the start-up was over before the signal; -SIGINT: it was
    # over and the interpreter was shutting down (past Python's handler: the default action, no
    # traceback). The property is the same in each: no traceback, no server left.
    allowed = (0, 130, -signal.SIGINT) if b"started" in out else (130,)
    assert code in allowed, (code, out, err)
    deadline = time.monotonic() + SERVER_GONE_TIMEOUT
    while _servers_of(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _servers_of(proc.pid) == []


@pytest.mark.slow
def test_sigint_stops_a_viewer_started_with_sigint_ignored(tmp_path):
    proc = _start_cli_view(tmp_path, ignore_sigint=True)
    seen = _wait_line(proc, "press Ctrl-C", START_TIMEOUT)
    assert "meshcat viewer: http://127.0.0.1:" in seen, seen
    proc.send_signal(signal.SIGINT)
    code, err = _finish(proc)
    assert code == 0 and "Traceback" not in err, (code, err)


def test_cli_export_open_opens_the_written_file(tmp_path, monkeypatch):
    import webbrowser

    from ppm_pin.cli import main

    opened = []
    monkeypatch.setattr(webbrowser, "open", lambda url, new=0: opened.append(url))
    out = tmp_path / "scene.html"
    assert main(["view", "--export", str(out), "--open"]) == 0
    assert opened == [out.resolve().as_uri()]
