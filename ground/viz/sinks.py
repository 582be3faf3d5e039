"""Where a recording goes: always a ``.rrd`` file, plus optionally a live viewer.

Modes (:class:`ViewerMode` via :func:`open_recording`):

- ``none``: the file only (headless machines, tests, replays);
- ``spawn``: start the native viewer (the ``rerun`` executable of the rerun-sdk wheel) bound
  to 127.0.0.1 (the viewer's default is 0.0.0.0, every interface) and stream to it; a
  viewer already listening on that port is reused. The viewer is detached from our process
  group: it stays open after the flight (close it yourself) and Ctrl-C in the terminal does
  not close it;
- ``auto``: ``spawn`` when a viewer can start (a display: ``DISPLAY`` or ``WAYLAND_DISPLAY``
  on Linux; always on macOS and Windows), else ``none``;
- ``connect``: stream to a viewer or proxy already running at a ``rerun+http://.../proxy``
  URL;
- ``serve``: start a web-viewer server (``rerun --serve-web``) bound to 127.0.0.1 and print
  the address to open in a browser; the server is ours and stops when the recording closes.

A live sink that fails (no viewer binary, a viewer that does not come up) is reported by
:attr:`LiveView.notes` and the recording goes on to the file.

Closing a recording optimises its file (:func:`optimize_rrd`: ``rerun rrd optimize``, which
merges the many small chunks a live recording writes into few large ones, 5x fewer on a
flight, so the viewer opens it faster and ``rerun rrd stats`` finds nothing to improve).

Analytics: Rerun's viewer and CLI send anonymous usage data unless opted out
(``rerun analytics disable``, a per-user setting). The processes started here get ``CI=1``
in their environment, which Rerun's analytics pipeline treats as "disabled on CI"
(crates/utils/re_analytics/src/native/pipeline.rs), so nothing we start reports usage.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import shutil
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import rerun as rr

from ground.errors import GroundError
from ground.folders import make_folder
from ground.viz.procs import (  # noqa: F401 - re-exported
    DEFAULT_VIEWER_PORT,
    DEFAULT_WEB_GRPC_PORT,
    DEFAULT_WEB_PORT,
    die_with_parent,
    terminate,
)
from ground.viz.style import APP_ID

log = logging.getLogger(__name__)

VIEWER_MODES = ("auto", "spawn", "connect", "serve", "none")
LOOPBACK = "127.0.0.1"


def display_available(env: dict[str, str] | None = None, platform: str | None = None) -> bool:
    """True when a native viewer window can open (module docstring)."""
    e = os.environ if env is None else env
    p = sys.platform if platform is None else platform
    if p.startswith("linux") or "bsd" in p:
        return bool(e.get("DISPLAY") or e.get("WAYLAND_DISPLAY"))
    return True


def rerun_executable() -> str | None:
    """The ``rerun`` binary shipped in the rerun-sdk wheel (``rerun_cli/rerun``), else one on
    PATH; None if there is none."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.submodule_search_locations:
        for d in spec.submodule_search_locations:
            for name in ("rerun", "rerun.exe"):
                p = Path(d) / name
                if p.is_file() and os.access(p, os.X_OK):
                    return str(p)
    return shutil.which("rerun")


def rerun_env() -> dict[str, str]:
    """The environment for rerun processes we start: ours, analytics off (module
    docstring), no first-run banner."""
    env = dict(os.environ)
    env["CI"] = env.get("CI") or "1"
    env["RERUN_APP_ONLY"] = "true"
    return env


def port_open(host: str, port: int, timeout_s: float = 0.2) -> bool:
    """True when something accepts TCP connections on host:port."""
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def _wait_port(host: str, port: int, proc: subprocess.Popen | None, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if port_open(host, port):
            return True
        if proc is not None and proc.poll() is not None:
            return False
        time.sleep(0.05)
    return False


@dataclass
class LiveView:
    """An open recording: the stream, its file, the live sink and the process we started."""

    rec: rr.RecordingStream
    rrd_path: Path
    mode: str
    url: str | None = None
    web_url: str | None = None
    process: subprocess.Popen | None = None
    owns_process: bool = False
    notes: list[str] = field(default_factory=list)
    _closed: bool = False

    def describe(self) -> list[str]:
        """Lines for the user: where the recording goes and how to watch it."""
        out = list(self.notes)
        if self.mode == "spawn" and self.url:
            out.append(f"live view: Rerun viewer on {self.url}")
        elif self.mode == "connect" and self.url:
            out.append(f"live view: streaming to {self.url}")
        elif self.mode == "serve" and self.web_url:
            out.append(f"live view: open {self.web_url} in a browser")
        out.append(f"recording: {self.rrd_path} (open it with: rerun {self.rrd_path})")
        return out

    def close(self, optimize: bool = True) -> None:
        """Flush and close the file (it gets its footer) and the live sink; stop the web
        server we started; optimise the file (``optimize``: :func:`optimize_rrd`; a failure
        is a note, the file stays as written). Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self.rec.flush()
        finally:
            self.rec.disconnect()
            if self.process is not None and self.owns_process:
                terminate(self.process)
        if optimize:
            note = optimize_rrd(self.rrd_path)
            if note:
                self.notes.append(note)
                log.warning("%s", note)


#: Wall seconds ``rerun rrd optimize`` may take (a 25,000 ft flight: well under a second).
OPTIMIZE_TIMEOUT_S = 120.0


def optimize_rrd(path: str | os.PathLike) -> str | None:
    """Optimise a closed ``.rrd`` file in place (``rerun rrd optimize``, module docstring):
    written beside it, then renamed over it. Returns None, or a note saying why the file was
    left as it is (no rerun executable, the command failed)."""
    p = Path(path)
    exe = rerun_executable()
    if exe is None:
        return f"{p}: not optimised (no rerun executable)"
    if not p.is_file():
        return f"{p}: not optimised (not a regular file)"
    tmp = p.with_name(f".{p.name}.optimized")
    try:
        # it dies with us (Linux: the parent-death signal): killed half-way, we leave the
        # file as it was written, and no optimiser behind
        r = subprocess.run([exe, "rrd", "optimize", str(p), "-o", str(tmp)], env=rerun_env(),
                           stdin=subprocess.DEVNULL, capture_output=True, text=True,
                           timeout=OPTIMIZE_TIMEOUT_S, preexec_fn=die_with_parent)
    except (OSError, subprocess.TimeoutExpired) as exc:
        tmp.unlink(missing_ok=True)
        return f"{p}: not optimised ({exc})"
    if r.returncode != 0 or not tmp.is_file():
        tmp.unlink(missing_ok=True)
        last = (r.stderr.strip().splitlines() or ["?"])[-1]
        return f"{p}: not optimised (rerun rrd optimize: {last})"
    try:
        os.replace(tmp, p)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        return f"{p}: not optimised ({exc.strerror})"
    return None


def open_recording(rrd_path: str | os.PathLike, *, mode: str = "none",
                   connect_url: str | None = None, port: int = DEFAULT_VIEWER_PORT,
                   web_port: int = DEFAULT_WEB_PORT, web_grpc_port: int = DEFAULT_WEB_GRPC_PORT,
                   recording_id: str | None = None, name: str | None = None,
                   spawn_timeout_s: float = 10.0) -> LiveView:
    """A recording stream writing ``rrd_path`` (folders created) and, per ``mode``, a live
    sink (module docstring); the layout is the logger's to send (:class:`ground.viz.blueprint.
    BlueprintSender`).

    GroundError for an unknown mode, ``connect`` without a URL, or a file that cannot be
    created. A live sink that cannot start becomes a note, not an error.
    """
    if mode not in VIEWER_MODES:
        raise GroundError(f"viewer mode must be one of {', '.join(VIEWER_MODES)}, got {mode!r}")
    if mode == "connect" and not connect_url:
        raise GroundError("viewer mode 'connect' needs a URL (rerun+http://HOST:PORT/proxy)")
    path = Path(rrd_path)
    if str(path.parent) not in ("", "."):
        make_folder(path.parent)
    try:
        with open(path, "wb"):
            pass
    except OSError as exc:
        raise GroundError(f"cannot write the recording {path}: {exc.strerror}",
                          data=str(path)) from exc
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
    if name:
        rec.send_recording_name(name)
    view = LiveView(rec, path, "none")
    if mode == "auto":
        mode = "spawn" if display_available() else "none"
        if mode == "none":
            view.notes.append("no display: recording only")
    sinks: list = [rr.FileSink(str(path))]
    live = None
    if mode == "spawn":
        live = _spawn_viewer(view, port, spawn_timeout_s)
    elif mode == "connect":
        live = connect_url
        view.url = connect_url
    elif mode == "serve":
        live = _serve_web(view, web_port, web_grpc_port, spawn_timeout_s)
    if live is not None:
        sinks.insert(0, rr.GrpcSink(live))
        view.mode = mode
    rec.set_sinks(*sinks)
    return view


def _spawn_viewer(view: LiveView, port: int, timeout_s: float) -> str | None:
    url = f"rerun+http://{LOOPBACK}:{port}/proxy"
    view.url = url
    if port_open(LOOPBACK, port):
        view.notes.append(f"a Rerun viewer already listens on {LOOPBACK}:{port}: using it")
        return url
    exe = rerun_executable()
    if exe is None:
        view.notes.append("no rerun executable found: recording only")
        return None
    cmd = [exe, "--bind", LOOPBACK, "--port", str(port), "--expect-data-soon",
           "--memory-limit", "50%"]
    try:
        proc = subprocess.Popen(cmd, env=rerun_env(), stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
    except OSError as exc:
        view.notes.append(f"cannot start the Rerun viewer ({exc.strerror}): recording only")
        return None
    view.process = proc
    if not _wait_port(LOOPBACK, port, proc, timeout_s):
        view.notes.append("the Rerun viewer did not come up: recording only")
        if proc.poll() is None:
            proc.terminate()
            proc.wait(5.0)
        view.process = None
        return None
    return url


def _serve_web(view: LiveView, web_port: int, grpc_port: int, timeout_s: float) -> str | None:
    exe = rerun_executable()
    if exe is None:
        view.notes.append("no rerun executable found: recording only")
        return None
    for p in (web_port, grpc_port):
        if port_open(LOOPBACK, p):
            view.notes.append(f"port {LOOPBACK}:{p} is taken: no web viewer, recording only")
            return None
    cmd = [exe, "--serve-web", "--bind", LOOPBACK, "--port", str(grpc_port),
           "--web-viewer-port", str(web_port)]
    try:
        # ours: it dies with us, even if we are killed (Linux: the parent-death signal)
        proc = subprocess.Popen(cmd, env=rerun_env(), stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True, preexec_fn=die_with_parent)
    except OSError as exc:
        view.notes.append(f"cannot start the web viewer ({exc.strerror}): recording only")
        return None
    view.process = proc
    view.owns_process = True
    if not (_wait_port(LOOPBACK, grpc_port, proc, timeout_s)
            and _wait_port(LOOPBACK, web_port, proc, timeout_s)):
        view.notes.append("the web viewer did not come up: recording only")
        if proc.poll() is None:
            proc.terminate()
            proc.wait(5.0)
        view.process = None
        view.owns_process = False
        return None
    url = f"rerun+http://{LOOPBACK}:{grpc_port}/proxy"
    view.url = url
    from urllib.parse import quote

    view.web_url = f"http://{LOOPBACK}:{web_port}/?url={quote(url, safe='')}"
    return url
