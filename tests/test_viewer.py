"""The meshcat viewer without a browser: scene contents, static export, server lifecycle, CLI.

The drawn geometry is checked against eq. (1) (an independent route from the
Pinocchio kinematics that poses it); the static HTML is decoded back into its
meshcat commands to check the animation it carries.
"""

from __future__ import annotations

import base64
import re
import socket
import subprocess
import sys
import time
import urllib.parse
import urllib.request

import numpy as np
import pytest
import umsgpack

from ppm_pin import forward_kinematics, inverse_kinematics
from ppm_pin.cli import main
from ppm_pin.errors import ActuatorRangeError, InputShapeError, TrajectoryError
from ppm_pin.paper.control import paper_move
from ppm_pin.paper.experiment import PAPER_EXPERIMENT
from ppm_pin.paper.viewer import MechanismViewer, _workspace_outline, export_html, show

from .states import box_corners_and_centre, box_states

POSITION_ATOL = 1e-9  # [m]: geometry placed by Pinocchio vs eq. (1)
BOUNDARY_ATOL = 1e-12  # [m]: workspace outline mapped back through eq. (2)
FLOAT32_ATOL = 1e-7  # [m]: positions sent to meshcat as float32
SERVER_GONE_TIMEOUT = 10.0  # [s]


@pytest.fixture(scope="module")
def view(params):
    with MechanismViewer(params) as v:
        yield v


def _port_open(url: str) -> bool:
    parts = urllib.parse.urlsplit(url)
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex((parts.hostname, parts.port)) == 0


def _pid_alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as f:
            return "\nState:\tZ" not in f.read()  # a zombie has exited
    except FileNotFoundError:
        return False


def _wait_gone(pid: int) -> bool:
    deadline = time.monotonic() + SERVER_GONE_TIMEOUT
    while time.monotonic() < deadline:
        if not _pid_alive(pid):
            return True
        time.sleep(0.05)
    return False


def scene_commands(html: str) -> list[dict]:
    """The meshcat commands inlined in a static page, decoded."""
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


# ---------------------------------------------------------------- workspace
def test_workspace_outline_is_the_image_of_the_box_boundary(params):
    outline = _workspace_outline(params, points_per_edge=40)
    assert outline.shape == (160, 2)
    q = inverse_kinematics(outline, params)  # eq. (2): back onto the actuator box
    lo, hi = np.array(params.actuator_lower), np.array(params.actuator_upper)
    gap_to_boundary = np.min(np.abs(np.concatenate([q - lo, hi - q], axis=1)), axis=1)
    np.testing.assert_allclose(gap_to_boundary, 0.0, atol=BOUNDARY_ATOL)
    corners = forward_kinematics(box_corners_and_centre(params)[:4], params)
    for corner in corners:
        assert np.min(np.linalg.norm(outline - corner, axis=1)) < BOUNDARY_ATOL


def test_workspace_outline_encloses_every_reachable_point(params):
    from matplotlib.path import Path as Polygon

    polygon = Polygon(_workspace_outline(params))
    q, _ = box_states(500, seed=6, params=params, margin=1e-4)
    assert np.all(polygon.contains_points(forward_kinematics(q, params)))
    outside = forward_kinematics(box_corners_and_centre(params)[4], params) + [0.0, 0.05]
    assert not polygon.contains_point(outside)


def test_workspace_outline_rejects_too_few_points(params):
    with pytest.raises(InputShapeError, match="points_per_edge"):
        _workspace_outline(params, points_per_edge=1)


# ------------------------------------------------------------ posed scene
@pytest.mark.parametrize("index", range(5))
def test_markers_sit_on_the_closed_loop_and_G_where_eq1_puts_them(view, params, index):
    q = box_corners_and_centre(params)[index]
    view.display(q)
    placed = {name.removeprefix("ppm/visuals/"): T[:3, 3] for name, T in view.placements().items()}
    G = forward_kinematics(q, params)
    P = G - [0.0, params.dy]
    tips = [placed["link2_tip_platform/tip_marker"], placed["link4_tip_platform/tip_marker"]]
    apex = placed["link2_tip_platform/apex_marker"]
    for point in (*tips, apex):
        np.testing.assert_allclose(point[:2], P, atol=POSITION_ATOL)
    np.testing.assert_allclose(placed["end_effector_0"][:2], G, atol=POSITION_ATOL)
    # Sliders ride on the rail at d1 and d3.
    np.testing.assert_allclose([placed["slider_1_0"][0], placed["slider_3_0"][0]], q, atol=POSITION_ATOL)


def test_one_halo_per_platform_point_and_one_dot_per_link_tip(view):
    names = [n for n in view.placements() if n.endswith("_marker")]
    assert sorted(n.rsplit("/", 1)[-1] for n in names) == ["apex_marker", "tip_marker", "tip_marker"]


def test_display_rejects_bad_configurations(view, params):
    with pytest.raises(ActuatorRangeError):
        view.display([params.d1_min - 1e-3, params.d3_max])
    with pytest.raises(InputShapeError):
        view.display(box_corners_and_centre(params))


# -------------------------------------------------------------- animation
def test_static_html_carries_the_animation_of_the_paper_move(view, params):
    move = paper_move(params)
    n_frames = view.animate_trajectory(move, time_scale=10.0, fps=20)
    assert n_frames == 15  # 70 ms x 10 x 20 fps = 14 intervals
    html = view.static_html()
    # Nothing to fetch: no external script, stylesheet or image.
    assert re.findall(r"""(?:src|href)\s*=\s*["']?(?:https?:)?//""", html) == []
    commands = scene_commands(html)
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    tracks = {a["path"]: a["clip"]["tracks"] for a in animation["animations"]}
    for slider, i in (("slider_1_0", 0), ("slider_3_0", 1)):
        track = next(t for p, t in tracks.items() if p.endswith(slider))
        keys = next(t for t in track if t["name"] == ".position")["keys"]
        assert [k["time"] for k in keys] == list(range(n_frames))
        # The sliders' boxes are centred on their joints: world X = d1, d3 along the move.
        x = np.array([k["value"][0] for k in keys])
        np.testing.assert_allclose(x[[0, -1]], [move.q0[i], move.q1[i]], atol=POSITION_ATOL)
        assert np.all(np.diff(x) >= 0.0)  # both actuators move +X in this move
    # G's path is drawn through the move, from start to goal.
    (path,) = [c for c in commands if c["type"] == "set_object" and c["path"].endswith("g_path")]
    xyz = np.frombuffer(
        path["object"]["geometries"][0]["data"]["attributes"]["position"]["array"].data, np.float32
    )
    xy = xyz.reshape(-1, 3)[:, :2]
    np.testing.assert_allclose(
        xy[[0, -1]], [PAPER_EXPERIMENT.start_xy, PAPER_EXPERIMENT.goal_xy], atol=FLOAT32_ATOL * 10
    )


def test_animate_samples_validated(view):
    t = np.linspace(0.0, 0.07, 8)
    q = paper_move().sample(t)[0]
    assert view.animate(t, q, time_scale=5.0, fps=10) == 5
    with pytest.raises(InputShapeError):
        view.animate(t, q[:-1])
    with pytest.raises(TrajectoryError, match="increasing"):
        view.animate(t[::-1], q)
    with pytest.raises(TrajectoryError, match="time_scale"):
        view.animate(t, q, time_scale=0.0)


# --------------------------------------------------------- server lifecycle
def test_server_listens_on_loopback_only_and_stops_on_close(params):
    v = MechanismViewer(params, workspace=False)
    pid, url = v.server_pid, v.url
    assert url.startswith("http://127.0.0.1:")
    with urllib.request.urlopen(url, timeout=5) as page:
        assert b"main.min.js" in page.read()
    v.close()
    v.close()  # idempotent
    assert v.closed and "closed" in repr(v)
    assert _wait_gone(pid)
    assert not _port_open(url)


def test_a_borrowed_meshcat_visualizer_is_left_open(params):
    import meshcat

    from ppm_pin.viewer.base import _ServerProcess

    server = _ServerProcess()
    try:
        vis = meshcat.Visualizer(zmq_url=server.zmq_url)
        with MechanismViewer(params, viewer=vis) as view:
            assert view.server_pid is None and view.url == vis.url()
        vis["after_close"].set_property("visible", True)  # still talks to its server
        vis.window.zmq_socket.close(linger=0)
    finally:
        server.stop()
    assert _wait_gone(server.pid)


def test_show_animates_sampled_motion_and_returns_a_running_viewer(params):
    t = np.linspace(0.0, 0.07, 15)
    q = paper_move(params).sample(t)[0]
    with show(motion=(t, q), params=params, time_scale=2.0) as view:
        assert _port_open(view.url)
        np.testing.assert_allclose(view.q, q[0])  # the first frame stays on display
    assert not _port_open(view.url)
    with pytest.raises(InputShapeError, match="motion"):
        show(motion="not a motion", params=params)


def test_open_browser_hands_the_url_to_webbrowser(params, monkeypatch):
    import webbrowser

    opened = []
    monkeypatch.setattr(webbrowser, "open", lambda url, new=0: opened.append(url) or True)
    with show(params=params, open_browser=True, workspace=False) as view:
        assert opened == [view.url]


_ORPHAN_SCRIPT = """
import sys, time
from ppm_pin.viewer.base import _ServerProcess
server = _ServerProcess()
print(server.pid, server.web_url, flush=True)
time.sleep(60)
"""


def test_server_stops_by_itself_when_its_python_process_is_killed():
    child = subprocess.Popen([sys.executable, "-c", _ORPHAN_SCRIPT], stdout=subprocess.PIPE, text=True)
    try:
        pid_text, url = child.stdout.readline().split()
        server_pid = int(pid_text)
        assert _pid_alive(server_pid) and _port_open(url)
    finally:
        child.kill()  # no clean-up code runs in the child
        child.wait()
        child.stdout.close()
    assert _wait_gone(server_pid)


# -------------------------------------------------------------------- CLI
def test_cli_export_writes_an_offline_page_with_the_animation(tmp_path):
    out = tmp_path / "scene.html"
    assert main(["view", "--animate", "--time-scale", "5", "--export", str(out)]) == 0
    commands = scene_commands(out.read_text(encoding="utf-8"))
    assert sum(c["type"] == "set_animation" for c in commands) == 1


def test_cli_q_is_in_millimetres(tmp_path, capsys):
    out = tmp_path / "scene.html"
    assert main(["view", "--q", "79.5", "139.5", "--no-workspace", "--export", str(out)]) == 0
    assert out.is_file()
    # Metres by mistake: out of range, and the message says the unit.
    assert main(["view", "--q", "0.0795", "0.1395", "--export", str(out)]) == 2
    assert "in mm" in capsys.readouterr().err


def test_export_html_function_matches_the_default_start_point(tmp_path, params):
    path = export_html(tmp_path / "start.html", params=params)
    commands = scene_commands(path.read_text(encoding="utf-8"))
    transforms = {c["path"]: c["matrix"] for c in commands if c["type"] == "set_transform"}
    G = next(np.asarray(m) for p, m in transforms.items() if p.endswith("end_effector_0"))
    # meshcat matrices are column-major: the translation is elements 12..14.
    np.testing.assert_allclose(G[12:14], PAPER_EXPERIMENT.start_xy, atol=FLOAT32_ATOL)


@pytest.mark.slow
def test_cli_simulate_animates_a_closed_loop_run_that_ends_at_the_goal(tmp_path):
    out = tmp_path / "simulated.html"
    assert main(["view", "--simulate", "--time-scale", "2", "--export", str(out)]) == 0
    commands = scene_commands(out.read_text(encoding="utf-8"))
    assert sum(c["type"] == "set_animation" for c in commands) == 1
    (path,) = [c for c in commands if c["type"] == "set_object" and c["path"].endswith("g_path")]
    xyz = np.frombuffer(
        path["object"]["geometries"][0]["data"]["attributes"]["position"]["array"].data, np.float32
    )
    xy = xyz.reshape(-1, 3)[:, :2]
    # The simulated G starts at rest on the start point and settles within the paper's +-10 um band.
    np.testing.assert_allclose(xy[0], PAPER_EXPERIMENT.start_xy, atol=PAPER_EXPERIMENT.accuracy_band)
    np.testing.assert_allclose(xy[-1], PAPER_EXPERIMENT.goal_xy, atol=PAPER_EXPERIMENT.accuracy_band)


# ------------------------------------------------------- server handshake
def _server_prints_at_start(tmp_path, monkeypatch, code: str) -> None:
    """Make every Python process started from now on run ``code`` first (a sitecustomize on PYTHONPATH)."""
    (tmp_path / "sitecustomize.py").write_text(code, encoding="utf-8")
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))


def test_server_output_neither_reaches_stdout_nor_confuses_the_handshake(tmp_path, monkeypatch, capfd):
    from ppm_pin.viewer.base import _ServerProcess

    noise = "zmq_url=tcp://127.0.0.1:1 web_url=http://127.0.0.1:1/static/ (not the server's)"
    _server_prints_at_start(
        tmp_path, monkeypatch, f"import sys\nprint({noise!r})\nprint('x', file=sys.stderr)\n"
    )
    server = _ServerProcess()
    try:
        assert server.zmq_url.startswith("tcp://127.0.0.1:") and not server.zmq_url.endswith(":1")
        assert _port_open(server.web_url)
    finally:
        server.stop()
    out, err = capfd.readouterr()
    assert noise not in out and noise not in err


def test_a_server_that_dies_at_start_is_a_viewer_error_with_its_output(tmp_path, monkeypatch):
    from ppm_pin.errors import ViewerError
    from ppm_pin.viewer.base import _ServerProcess

    _server_prints_at_start(
        tmp_path, monkeypatch, "import os\nprint('cannot bind, giving up', flush=True)\nos._exit(3)\n"
    )
    with pytest.raises(ViewerError, match=r"(?s)exit code 3.*cannot bind, giving up"):
        _ServerProcess()


def test_the_server_without_a_ready_pipe_reports_on_stdout():
    from pathlib import Path

    import ppm_pin.viewer.base as base

    script = Path(base.__file__).with_name("_server.py")
    proc = subprocess.Popen([sys.executable, "-u", str(script)], stdout=subprocess.PIPE, text=True)
    try:
        import json

        ready = json.loads(proc.stdout.readline())
        assert _port_open(ready["web_url"]) and ready["zmq_url"].startswith("tcp://127.0.0.1:")
    finally:
        proc.terminate()
        proc.wait(SERVER_GONE_TIMEOUT)
        proc.stdout.close()


# ------------------------------------------------------------ export paths
def test_export_html_errors_are_typed_and_no_file_is_overwritten_unasked(view, tmp_path):
    from ppm_pin.errors import ArgumentTypeError, OutputExistsError, OutputPathError

    target = tmp_path / "scene.html"
    target.write_text("the user's own page", encoding="utf-8")
    with pytest.raises(OutputExistsError, match="overwrite=True"):
        view.export_html(target)
    assert target.read_text(encoding="utf-8") == "the user's own page"
    assert view.export_html(target, overwrite=True) == target
    assert "<html" in target.read_text(encoding="utf-8").lower()
    with pytest.raises(OutputPathError, match="does not exist"):
        view.export_html(tmp_path / "missing" / "scene.html")
    with pytest.raises(OutputPathError, match="is a directory"):
        view.export_html(tmp_path)
    with pytest.raises(OutputPathError, match="empty"):
        view.export_html("")
    with pytest.raises(ArgumentTypeError):
        view.export_html(3)
    with pytest.raises(OutputPathError, match="cannot write"):
        view.export_html("/proc/scene.html")


def test_export_html_function_checks_the_path_before_starting_a_server(tmp_path, monkeypatch):
    from ppm_pin.errors import OutputExistsError
    from ppm_pin.viewer import base

    started = []
    monkeypatch.setattr(base, "_ServerProcess", lambda *a, **k: started.append(a) or pytest.fail("started"))
    target = tmp_path / "scene.html"
    target.write_text("keep me", encoding="utf-8")
    with pytest.raises(OutputExistsError):
        export_html(target)
    assert started == [] and target.read_text(encoding="utf-8") == "keep me"
