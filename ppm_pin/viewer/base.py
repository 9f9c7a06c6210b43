"""What the package's meshcat viewers share: their server, their lifecycle and their outputs.

:class:`SceneViewer` is the base of :class:`~ppm_pin.viewer.ChainViewer` (any
closed chain, and through it the paper's
:class:`~ppm_pin.paper.viewer.MechanismViewer`). It owns

* the **server**: by default a loopback-only meshcat server subprocess
  (:mod:`._server`) started for the viewer and stopped by :meth:`~SceneViewer.close`
  (or, at the latest, when the viewer is garbage-collected or the process
  exits); or a borrowed ``meshcat.Visualizer``, left open. The server reports
  its addresses on a pipe of its own (``--ready-fd``), not on its stdout: what
  it or its libraries print goes to its log (shown if it fails to start), never
  to the user's terminal, and cannot be taken for the handshake;
* **start-up under Ctrl-C**: SIGINT is held while a viewer starts, then the
  half-built viewer is closed and ``KeyboardInterrupt`` raised, so no server
  is left behind;
* the **outputs**: :meth:`~SceneViewer.static_html` (a self-contained page),
  :meth:`~SceneViewer.export_html` (typed errors; an existing file is replaced
  only with ``overwrite=True``), :meth:`~SceneViewer.jupyter_cell` and
  ``_repr_html_`` (the page inline, for notebooks on a remote kernel),
  :meth:`~SceneViewer.wait` and :meth:`~SceneViewer.open`.
"""

from __future__ import annotations

import contextlib
import html
import io
import ipaddress
import json
import logging
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import warnings
import weakref
from pathlib import Path

import numpy as np

from .._files import output_path, write_text_file
from ..errors import OptionalDependencyError, OutputExistsError, ViewerError

__all__ = ["SceneViewer", "check_export_path", "check_host_port", "hex_colour"]

log = logging.getLogger(__name__)

_MAX_FRAMES = 20_000
"""Most frames of one animation (about 11 minutes at 30 fps; each frame is one set of transforms
in the page, and meshcat builds them all before playing)."""

_SERVER_START_TIMEOUT = 60.0
"""Longest wait [s] for the meshcat server to report its addresses (it imports tornado and zmq)."""
_SERVER_STOP_TIMEOUT = 5.0  # [s]
_ZMQ_TIMEOUT_MS = 60_000


def _require_meshcat() -> None:
    try:
        with warnings.catch_warnings():
            # meshcat 0.3.2 imports zmq.eventloop.ioloop, deprecated since pyzmq 17: not ours to fix.
            warnings.filterwarnings("ignore", "zmq.eventloop.ioloop is deprecated", DeprecationWarning)
            import meshcat  # noqa: F401
            from pinocchio.visualize import MeshcatVisualizer  # noqa: F401
    except ImportError as exc:  # pragma: no cover - meshcat is a dependency
        raise OptionalDependencyError("the viewer needs meshcat (pip install 'meshcat>=0.3.2')") from exc


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        try:
            return all(ipaddress.ip_address(a[4][0]).is_loopback for a in socket.getaddrinfo(host, None))
        except OSError:
            return False


def hex_colour(rgb) -> int:
    """meshcat's integer ``0xRRGGBB`` of an RGB(A) colour with channels in 0..1 (alpha ignored)."""
    r, g, b = (int(round(255 * c)) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


def check_host_port(host, port) -> None:
    """A typed :class:`~ppm_pin.errors.ViewerError` unless ``host`` is a non-empty name and ``port``
    None or an integer in [1, 65535]."""
    if not isinstance(host, str) or not host.strip():
        raise ViewerError(f"host must be a non-empty host name or IP address, got {host!r}")
    if port is not None and (isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535):
        raise ViewerError(
            f"port must be None (first free from 7000) or an integer in [1, 65535], got {port!r}"
        )


def check_export_path(path, overwrite: bool) -> Path:
    """``path`` checked as an HTML file to write (before any server starts); see :meth:`SceneViewer.export_html`."""
    target = output_path(path, "scene.html")
    if not overwrite and (target.exists() or target.is_symlink()):
        raise OutputExistsError(f"{str(target)!r} exists; pass overwrite=True to replace it")
    return target


@contextlib.contextmanager
def _sigint_held():
    """Hold SIGINT for the block (main thread only): yields a list that records whether one came.

    The caller acts on it once its state is consistent; a Ctrl-C can no longer
    land between starting a server and recording it (which left servers running).
    """
    if threading.current_thread() is not threading.main_thread():
        yield []
        return
    received: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    try:
        yield received
    finally:
        signal.signal(signal.SIGINT, previous)


class _ServerProcess:
    """A loopback-only meshcat server subprocess (see :mod:`._server`).

    The child writes one JSON line ``{"zmq_url": ..., "web_url": ...}`` on a
    pipe it inherits (``--ready-fd``) and closes it; its stdout and stderr go to
    a log file, read back only for the message when it fails to start.
    """

    def __init__(self, host: str = "127.0.0.1", port: int | None = None) -> None:
        self._log = tempfile.TemporaryFile()
        # Run as a script, not ``-m ppm_pin...``: importing the package would load Pinocchio for nothing.
        script = Path(__file__).with_name("_server.py")
        read_end, write_end = os.pipe()
        cmd = [sys.executable, "-u", str(script), "--parent-pid", str(os.getpid()), "--host", host]
        cmd += ["--ready-fd", str(write_end)]
        if port is not None:
            cmd += ["--port", str(port)]
        try:
            # Own session: a Ctrl-C in the terminal reaches the viewer, which then stops the server.
            self.proc = subprocess.Popen(
                cmd,
                stdout=self._log,
                stderr=self._log,
                stdin=subprocess.DEVNULL,
                pass_fds=(write_end,),
                start_new_session=True,
            )
        except BaseException:
            os.close(read_end)
            self._log.close()
            raise
        finally:
            os.close(write_end)  # the child holds its copy: end of file once it is written or it dies
        try:
            ready = self._read_ready(read_end)
            self.zmq_url, self.web_url = str(ready["zmq_url"]), str(ready["web_url"])
        except BaseException:
            self.stop()
            raise
        finally:
            os.close(read_end)

    def _read_ready(self, fd: int) -> dict:
        """The child's JSON line from the pipe (until end of file), or a ViewerError saying why not."""
        chunks: list[bytes] = []
        deadline = time.monotonic() + _SERVER_START_TIMEOUT
        while True:
            left = deadline - time.monotonic()
            if left <= 0.0:
                raise self._failure(f"no addresses within {_SERVER_START_TIMEOUT:g} s", b"".join(chunks))
            readable, _, _ = select.select([fd], [], [], min(left, 0.5))
            if not readable:
                continue
            chunk = os.read(fd, 4096)
            if not chunk:
                break
            chunks.append(chunk)
        text = b"".join(chunks)
        try:
            ready = json.loads(text.decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            raise self._failure("no addresses", text) from None
        if not isinstance(ready, dict) or not {"zmq_url", "web_url"} <= set(ready):
            raise self._failure("incomplete addresses", text)
        return ready

    def _failure(self, what: str, got: bytes) -> ViewerError:
        with contextlib.suppress(subprocess.TimeoutExpired):  # the pipe closes just before the exit
            self.proc.wait(1.0)
        self._log.seek(0)
        err = self._log.read().decode("utf-8", "replace").strip()
        return ViewerError(
            f"the meshcat server did not start ({what}: got {got.decode('utf-8', 'replace')!r} on its "
            f"ready pipe; exit code {self.proc.returncode}); its output:\n{err}"
        )

    @property
    def pid(self) -> int:
        return self.proc.pid

    def stop(self) -> None:
        _stop_process(self.proc, self._log)


def _stop_process(proc: subprocess.Popen, log_file) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(_SERVER_STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    log_file.close()


def _release(window, server: _ServerProcess | None) -> None:
    # Called by close() or, at the latest, by the weakref finalizer at exit;
    # only what the viewer created itself (a borrowed window is left open).
    if window is not None:
        with contextlib.suppress(Exception):
            window.zmq_socket.close(linger=0)
    if server is not None:
        server.stop()


class SceneViewer:
    """Base of the meshcat viewers: server, start-up, outputs and shutdown (see the module docstring).

    A subclass calls :meth:`_init_lifecycle` first, then builds itself inside
    ``with self._starting():``, calling :meth:`_connect` to get
    :attr:`viewer` (a ``meshcat.Visualizer``) once its inputs are checked.
    """

    _title = "meshcat scene"
    """What the notebook iframe's title says the scene is."""

    @staticmethod
    def _frame_times(t0: float, t1: float, time_scale: float, fps: int) -> np.ndarray:
        """Times [s] of the animation frames: one per ``1/fps`` of playback, both ends included."""
        from ..errors import TrajectoryError

        if not (np.isfinite(time_scale) and time_scale > 0.0):
            raise TrajectoryError(f"time_scale must be a finite number > 0, got {time_scale!r}")
        if int(fps) != fps or fps < 1:
            raise TrajectoryError(f"fps must be a positive integer, got {fps!r}")
        # 1e-9 absorbs round-off in the product.
        frames = (t1 - t0) * time_scale * fps
        if not frames <= _MAX_FRAMES:
            raise TrajectoryError(
                f"the animation would have {frames:.3g} frames ({t1 - t0:g} s x time_scale {time_scale:g} x "
                f"fps {fps}), more than {_MAX_FRAMES}: lower the time scale or the frame rate"
            )
        n = max(2, int(np.ceil(frames - 1e-9)) + 1)
        return np.linspace(t0, t1, n)

    def _play(self, node_placements, fps: int, repetitions: int, play: bool) -> int:
        """Set a meshcat animation: frame ``k`` puts each node of ``node_placements[k]`` at its 4x4."""
        import meshcat.animation

        anim = meshcat.animation.Animation(default_framerate=int(fps))
        for k, placements in enumerate(node_placements):
            with anim.at_frame(self.viewer, k) as frame:
                for node, T in placements.items():
                    frame[node].set_transform(T)
        self.viewer.set_animation(anim, play=play, repetitions=int(repetitions))
        return len(node_placements)

    def _init_lifecycle(self) -> None:
        self._server: _ServerProcess | None = None
        self._web_url: str | None = None
        self._finalizer = weakref.finalize(self, _release, None, None)  # replaced once a server runs

    @contextlib.contextmanager
    def _starting(self):
        """Build the viewer: SIGINT held until its state is consistent; anything raised closes it."""
        with _sigint_held() as interrupted:
            try:
                # Imports too: trimesh (pulled in by pinocchio.visualize) wraps a KeyboardInterrupt raised
                # mid-import into a broken module instead of letting it through.
                _require_meshcat()
                yield
            except BaseException:
                self.close()
                raise
        if interrupted:
            self.close()
            raise KeyboardInterrupt

    def _connect(self, viewer, host: str, port: int | None) -> None:
        """Draw into ``viewer``, or start a server on ``host``/``port`` and a ``meshcat.Visualizer`` on it."""
        import meshcat
        import zmq

        owned_window = None
        if viewer is None:
            if not _is_loopback(host):
                log.warning(
                    "the viewer serves %s:%s to the network with no authentication: anyone who can reach "
                    "it sees and can change the scene; an SSH tunnel to 127.0.0.1 is safer",
                    host,
                    "auto" if port is None else port,
                )
            server = _ServerProcess(host, port)
            try:
                # meshcat prints the URL itself; the caller decides what to print.
                with contextlib.redirect_stdout(io.StringIO()):
                    viewer = meshcat.Visualizer(zmq_url=server.zmq_url)
                viewer.window.zmq_socket.setsockopt(zmq.RCVTIMEO, _ZMQ_TIMEOUT_MS)
            except BaseException:
                server.stop()
                raise
            self._server, owned_window = server, viewer.window
            self._web_url = server.web_url
        self.viewer = viewer
        self._finalizer.detach()
        self._finalizer = weakref.finalize(self, _release, owned_window, self._server)

    # ---------------------------------------------------------- queries
    @property
    def url(self) -> str:
        """Web address of the viewer (``http://127.0.0.1:<port>/static/`` for its own server)."""
        return self._web_url if self._web_url is not None else self.viewer.url()

    @property
    def server_pid(self) -> int | None:
        """Process id of the meshcat server this viewer started, or None."""
        return None if self._server is None else self._server.pid

    # ---------------------------------------------------------- output
    def static_html(self) -> str:
        """The scene (and animation) as one self-contained HTML page that works offline."""
        return self.viewer.static_html()

    def export_html(self, path, *, overwrite: bool = False) -> Path:
        """Write :meth:`static_html` to the file ``path`` and return it as a :class:`~pathlib.Path`.

        Args:
            path: The HTML file to write; its folder must exist.
            overwrite: Replace ``path`` if it exists (default: refuse).

        Raises:
            ArgumentTypeError: ``path`` is not a ``str`` or ``os.PathLike``.
            OutputExistsError: ``path`` exists and ``overwrite`` is False.
            OutputPathError: an empty path, a directory, a missing folder, or a file that cannot be written.
        """
        target = check_export_path(path, overwrite)
        return write_text_file(target, self.static_html(), overwrite=overwrite, example="scene.html")

    def jupyter_cell(self, height: int = 480):
        """The scene as an ``IPython.display.HTML`` cell: the self-contained page inline (``srcdoc``).

        It needs no connection from the browser to this machine's server, so it
        works on a remote kernel (JupyterHub, a tunnelled notebook); it is a
        snapshot: call it again after changing the scene.
        """
        try:
            from IPython.display import HTML
        except ImportError as exc:
            raise OptionalDependencyError("jupyter_cell() needs IPython (pip install ipython)") from exc
        return HTML(self._inline_html(height))

    def _inline_html(self, height: int = 480) -> str:
        if isinstance(height, bool) or not isinstance(height, int) or height < 50:
            raise ViewerError(f"height must be an integer >= 50 px, got {height!r}")
        page = html.escape(self.static_html(), quote=True)
        return (
            f'<iframe srcdoc="{page}" style="width: 100%; height: {height}px; border: none" '
            f'title="{html.escape(self._title)}"></iframe>'
        )

    def _repr_html_(self) -> str:
        """Notebook display: the self-contained scene inline (see :meth:`jupyter_cell`)."""
        return self._inline_html()

    def wait(self) -> None:
        """Block until Ctrl-C (SIGINT) or SIGTERM, then return (the caller closes the viewer).

        SIGINT is handled even when the process started with it ignored (a
        job put in the background by a shell script); both handlers are
        restored on return. Main thread only.
        """
        if threading.current_thread() is not threading.main_thread():
            raise ViewerError("wait() handles signals and must run in the main thread")

        def stop(signum, frame):
            raise KeyboardInterrupt

        previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
        try:
            while True:
                time.sleep(3600.0)
        except KeyboardInterrupt:
            pass
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    def open(self) -> None:
        """Open the viewer's URL in the default web browser."""
        import webbrowser

        webbrowser.open(self.url, new=2)

    def close(self) -> None:
        """Stop the meshcat server this viewer started (no-op for a borrowed viewer or twice)."""
        self._finalizer()

    @property
    def closed(self) -> bool:
        return not self._finalizer.alive

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else self.url
        return f"<{type(self).__name__} {state}>"
