"""The viewer in a real browser: headless Chromium screenshots of the exported page and the live viewer.

Each check reads pixels: the links' orange and the sliders' blue must cover a
good part of the picture (and not appear in a blank scene with the same
camera and background), and moving the mechanism 30 mm along +X must move the
orange pixels right by the amount the camera's projection predicts.

Screenshots go to pytest's temporary folders; set ``PPM_PIN_SCREENSHOT_DIR``
to get copies for inspection.
"""

from __future__ import annotations

import math
import os
import selectors
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.parse

import numpy as np
import pytest

from ppm_pin.cli import main
from ppm_pin.paper.viewer import _CAMERA_FOV_DEG, _COLOURS, SCENE_ROOT, MechanismViewer

from .browser import colour_mask, find_chromium, load_rgb, screenshot

pytestmark = pytest.mark.browser

LINK_ORANGE = (0.95, 0.55, 0.10)  # URDF material "link"
SLIDER_BLUE = (0.10, 0.35, 0.85)  # URDF material "slider"
G_RED = (0.85, 0.10, 0.10)  # URDF material "marker"
COLOUR_TOLERANCE = 0.12  # distance between brightness-normalised colours
MIN_COLOUR_PIXELS = 2000  # of 800 x 600: each colour must fill a visible part of the view
MIN_MARKER_PIXELS = 100  # G's sphere, about 3 mm across
BLANK_MAX_PIXELS = 20  # the same camera and background with nothing drawn
MIN_CHANGED_FRACTION = 0.02  # share of pixels that must change between two configurations
SHIFT_RTOL = 0.05  # centroid shift vs the pinhole projection; box side faces in perspective gave ~2 %
LIVE_DELAY_MS = 1000  # let the live page receive its scene over the WebSocket
LIVE_RETRY_DELAYS_MS = (LIVE_DELAY_MS, 3 * LIVE_DELAY_MS, 8 * LIVE_DELAY_MS)  # a loaded machine is slower
CLI_START_TIMEOUT = 60.0  # [s]
LIVE_SHOT_TIMEOUT = 20.0  # [s] one live screenshot takes 1-3 s; headless Chromium sometimes hangs on a
# live page (an open WebSocket and a virtual-time budget): give up on that run and try again

SHIFT = 0.030  # [m] along +X, same span d3 - d1: a pure translation of the mechanism
Q_LEFT = np.array([0.0645, 0.1245])
Q_RIGHT = Q_LEFT + SHIFT
LINK_TOP_Z = 0.004  # [m] height of the link boxes' centres in the URDF


@pytest.fixture(scope="module")
def chromium():
    exe = find_chromium()
    if exe is None:
        pytest.skip(
            "no Chromium found: install it with `bash scripts/setup_browser.sh` (Debian: apt-get install "
            "chromium) or point PPM_PIN_CHROMIUM at a Chromium/Chrome binary"
        )
    return exe


@pytest.fixture(scope="module")
def shoot(chromium, tmp_path_factory):
    folder = tmp_path_factory.mktemp("screenshots")
    keep = os.environ.get("PPM_PIN_SCREENSHOT_DIR")

    def take(url: str, name: str, **options) -> np.ndarray:
        png = screenshot(url, folder / f"{name}.png", **options)
        if keep:
            os.makedirs(keep, exist_ok=True)
            shutil.copy(png, os.path.join(keep, png.name))
        return load_rgb(png)

    return take


@pytest.fixture(scope="module")
def exported(params, tmp_path_factory):
    """Static pages of the mechanism at Q_LEFT and Q_RIGHT and of an empty scene, from one viewer."""
    folder = tmp_path_factory.mktemp("pages")
    # legend=False: the legend's static orange swatch would pull the orange centroid the shift is measured on
    with MechanismViewer(params, legend=False) as view:
        view.display(Q_LEFT)
        left = view.export_html(folder / "left.html")
        view.display(Q_RIGHT)
        right = view.export_html(folder / "right.html")
        view.viewer[SCENE_ROOT].delete()
        blank = view.export_html(folder / "blank.html")
        distance = view.camera_distance
    return {"left": left, "right": right, "blank": blank, "camera_distance": distance}


@pytest.fixture(scope="module")
def exported_shots(exported, shoot):
    """Screenshots of the three static pages, with every network request blocked."""
    return {
        name: shoot(exported[name].as_uri(), f"export_{name}", offline=True)
        for name in ("left", "right", "blank")
    }


def counts(rgb: np.ndarray) -> dict[str, int]:
    return {
        name: int(colour_mask(rgb, colour, COLOUR_TOLERANCE).sum())
        for name, colour in (("orange", LINK_ORANGE), ("blue", SLIDER_BLUE), ("red", G_RED))
    }


def orange_centroid_x(rgb: np.ndarray) -> float:
    return float(np.nonzero(colour_mask(rgb, LINK_ORANGE, COLOUR_TOLERANCE))[1].mean())


def expected_shift_px(rgb: np.ndarray, camera_distance: float) -> float:
    # Pinhole camera looking down, its vertical field of view over the image height.
    focal_px = 0.5 * rgb.shape[0] / math.tan(math.radians(0.5 * _CAMERA_FOV_DEG))
    return focal_px * SHIFT / (camera_distance - LINK_TOP_Z)


def is_drawn(rgb: np.ndarray) -> bool:
    c = counts(rgb)
    return (
        c["orange"] >= MIN_COLOUR_PIXELS and c["blue"] >= MIN_COLOUR_PIXELS and c["red"] >= MIN_MARKER_PIXELS
    )


def shoot_live(shoot, url: str, name: str) -> np.ndarray:
    """Screenshot a live page, waiting longer while its scene has not arrived over the WebSocket.

    The assertions on the result are unchanged; only the wait adapts to the machine's load.
    """
    for i, delay in enumerate(LIVE_RETRY_DELAYS_MS):
        try:
            rgb = shoot(url, name, delay_ms=delay, timeout=LIVE_SHOT_TIMEOUT)
        except RuntimeError:  # Chromium hung on the live page (seen under load): try again, waiting longer
            if i == len(LIVE_RETRY_DELAYS_MS) - 1:
                raise
            continue
        if is_drawn(rgb):
            break
    return rgb


def assert_mechanism_drawn(rgb: np.ndarray) -> None:
    c = counts(rgb)
    assert c["orange"] >= MIN_COLOUR_PIXELS, c
    assert c["blue"] >= MIN_COLOUR_PIXELS, c
    assert c["red"] >= MIN_MARKER_PIXELS, c


def assert_moved_right(before: np.ndarray, after: np.ndarray, camera_distance: float) -> None:
    changed = np.any(before != after, axis=-1).mean()
    assert changed >= MIN_CHANGED_FRACTION, changed
    shift = orange_centroid_x(after) - orange_centroid_x(before)
    expected = expected_shift_px(before, camera_distance)
    assert shift == pytest.approx(expected, rel=SHIFT_RTOL), (shift, expected)


def test_the_background_is_not_mistaken_for_the_mechanism():
    # The classifier itself: background colours never count, the URDF colours do.
    swatch = np.array(
        [[[int(255 * c) for c in _COLOURS[k]] for k in ("background_top", "background_bottom")]]
    )
    assert not colour_mask(swatch, LINK_ORANGE, COLOUR_TOLERANCE).any()
    assert not colour_mask(swatch, SLIDER_BLUE, COLOUR_TOLERANCE).any()
    shaded = np.array([[[int(0.6 * 255 * c) for c in LINK_ORANGE]]])  # orange in half shadow
    assert colour_mask(shaded, LINK_ORANGE, COLOUR_TOLERANCE).all()


def test_exported_page_draws_the_mechanism_offline(exported_shots):
    assert_mechanism_drawn(exported_shots["left"])
    blank = counts(exported_shots["blank"])
    assert max(blank.values()) <= BLANK_MAX_PIXELS, blank


def test_exported_page_follows_q(exported, exported_shots):
    assert_mechanism_drawn(exported_shots["right"])
    assert_moved_right(exported_shots["left"], exported_shots["right"], exported["camera_distance"])


def test_exported_animation_from_the_cli_renders(shoot, tmp_path):
    page = tmp_path / "paper_move.html"
    assert main(["view", "--animate", "--export", str(page)]) == 0
    assert_mechanism_drawn(shoot(page.as_uri(), "export_paper_move", offline=True))


def test_live_viewer_on_loopback_draws_and_follows_q(params, shoot):
    # legend=False: the legend's static orange swatch would pull the orange centroid the shift is measured on
    with MechanismViewer(params, legend=False) as view:
        assert view.url.startswith("http://127.0.0.1:")
        view.display(Q_LEFT)
        left = shoot_live(shoot, view.url, "live_left")
        view.display(Q_RIGHT)
        right = shoot_live(shoot, view.url, "live_right")
        distance = view.camera_distance
    assert_mechanism_drawn(left)
    assert_mechanism_drawn(right)
    assert_moved_right(left, right, distance)


def _read_url(proc: subprocess.Popen) -> str:
    """The URL line ``ppm-pin view`` prints, within CLI_START_TIMEOUT."""
    deadline = time.monotonic() + CLI_START_TIMEOUT
    seen = []
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        while time.monotonic() < deadline:
            if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
                break
            line = proc.stdout.readline()
            if not line:
                break
            seen.append(line)
            if line.startswith("meshcat viewer: "):
                return line.split(": ", 1)[1].strip()
    raise AssertionError(f"ppm-pin view printed no URL; output: {seen}")


def _port_open(url: str) -> bool:
    parts = urllib.parse.urlsplit(url)
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex((parts.hostname, parts.port)) == 0


def test_cli_view_serves_the_start_point_until_ctrl_c(shoot):
    proc = subprocess.Popen(
        [sys.executable, "-m", "ppm_pin", "view"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        url = _read_url(proc)
        assert url.startswith("http://127.0.0.1:")
        assert_mechanism_drawn(shoot_live(shoot, url, "cli_live_start"))
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        assert "stopping the viewer" in err
        assert not _port_open(url)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
