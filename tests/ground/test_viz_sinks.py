"""Where recordings go: the file always; a running viewer or proxy (connect, and spawn reusing
one); a web viewer served on loopback. The peers are real ``rerun`` processes (the binary of
the rerun-sdk wheel) run headless: ``--serve-grpc --save`` stands for a viewer and records
what it receives, so the test reads back what went over the wire."""

from __future__ import annotations

import subprocess
import time
import urllib.request
import warnings
from collections import Counter
from pathlib import Path

import pytest
import rerun as rr
from rerun.chunk import RrdReader

from ground.errors import GroundError
from ground.viz.sinks import (
    display_available,
    open_recording,
    port_open,
    rerun_env,
    rerun_executable,
)
from protocol.ports import free_port


def rows(path: Path) -> Counter:
    """Rows per entity; a file a server is still writing has no footer yet (rerun warns)."""
    c: Counter = Counter()
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*no footer.*")
        for ch in RrdReader(path).stream():
            c[ch.entity_path] += ch.num_rows
    return c


def log_some(rec: rr.RecordingStream, n: int = 25) -> None:
    for i in range(n):
        rec.set_time("fix", sequence=i)
        rec.log("series/x", rr.Scalars(float(i)))


class RerunServer:
    """``rerun --serve-grpc --bind 127.0.0.1 --port P --save F``: a headless stand-in for a
    viewer that records what it is sent."""

    def __init__(self, save: Path, port: int | None = None, connect: str | None = None) -> None:
        self.port = port or free_port()
        exe = rerun_executable()
        assert exe is not None
        cmd = [exe, "--bind", "127.0.0.1", "--port", str(self.port), "--save", str(save)]
        cmd += ["--connect", connect] if connect else ["--serve-grpc"]
        self.proc = subprocess.Popen(cmd, env=rerun_env(), stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 15
        while not port_open("127.0.0.1", self.port):
            assert self.proc.poll() is None and time.monotonic() < deadline, "no server"
            time.sleep(0.05)
        self.url = f"rerun+http://127.0.0.1:{self.port}/proxy"

    def stop(self, wait_for: Path | None = None, entity: str = "/series/x", n: int = 0) -> None:
        """Wait until ``wait_for`` holds ``n`` rows of ``entity`` (the server writes as it
        receives), then stop the server."""
        deadline = time.monotonic() + 15
        while wait_for is not None and time.monotonic() < deadline:
            try:
                if rows(wait_for)[entity] >= n:
                    break
            except (OSError, ValueError):
                pass
            time.sleep(0.1)
        self.proc.terminate()
        self.proc.wait(10)


def test_display_detection() -> None:
    assert display_available({"DISPLAY": ":0"}, "linux")
    assert display_available({"WAYLAND_DISPLAY": "wayland-0"}, "linux")
    assert not display_available({}, "linux")
    assert display_available({}, "darwin")
    assert display_available({}, "win32")


def test_file_only_recording(tmp_path) -> None:
    view = open_recording(tmp_path / "a" / "b.rrd")     # folders made
    log_some(view.rec)
    view.close()
    view.close()                                        # idempotent
    assert rows(tmp_path / "a" / "b.rrd")["/series/x"] == 25
    assert view.mode == "none"
    assert view.describe()[-1].endswith("(open it with: rerun " + str(tmp_path / "a" / "b.rrd")
                                        + ")")


def test_auto_without_a_display_records_only(tmp_path, monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    view = open_recording(tmp_path / "x.rrd", mode="auto")
    view.close()
    assert view.mode == "none" and view.process is None
    assert view.describe()[0] == "no display: recording only"


def test_bad_modes_are_user_errors(tmp_path) -> None:
    with pytest.raises(GroundError, match="viewer mode must be one of"):
        open_recording(tmp_path / "x.rrd", mode="window")
    with pytest.raises(GroundError, match="needs a URL"):
        open_recording(tmp_path / "x.rrd", mode="connect")
    (tmp_path / "dir.rrd").mkdir()
    with pytest.raises(GroundError, match="cannot write the recording"):
        open_recording(tmp_path / "dir.rrd")
    # a file where its folder should be: named, not the system's "File exists"
    (tmp_path / "plain").write_text("")
    with pytest.raises(GroundError, match=r"plain is a file, not a folder"):
        open_recording(tmp_path / "plain" / "x.rrd")
    with pytest.raises(GroundError, match=r"plain is a file, not a folder"):
        open_recording(tmp_path / "plain" / "deeper" / "x.rrd")


def test_connect_streams_to_a_running_viewer_and_writes_the_file(tmp_path) -> None:
    srv = RerunServer(tmp_path / "received.rrd")
    try:
        view = open_recording(tmp_path / "local.rrd", mode="connect", connect_url=srv.url)
        log_some(view.rec)
        view.close()
        assert view.mode == "connect"
    finally:
        srv.stop(tmp_path / "received.rrd", n=25)
    assert rows(tmp_path / "received.rrd")["/series/x"] == 25
    assert rows(tmp_path / "local.rrd")["/series/x"] == 25


def test_spawn_reuses_a_viewer_already_listening(tmp_path) -> None:
    srv = RerunServer(tmp_path / "received.rrd")
    try:
        view = open_recording(tmp_path / "local.rrd", mode="spawn", port=srv.port)
        log_some(view.rec)
        view.close()
        assert view.mode == "spawn" and view.process is None
        assert "already listens" in view.describe()[0]
    finally:
        srv.stop(tmp_path / "received.rrd", n=25)
    assert rows(tmp_path / "received.rrd")["/series/x"] == 25


def _listen_addresses(port: int) -> set[str]:
    """Local addresses of TCP sockets listening on ``port`` (/proc/net/tcp: state 0A)."""
    out = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        f = line.split()
        addr, p = f[1].split(":")
        if int(p, 16) == port and f[3] == "0A":
            out.add(".".join(str(int(addr[i:i + 2], 16)) for i in (6, 4, 2, 0)))
    return out


def test_serve_a_web_viewer_on_loopback(tmp_path) -> None:
    web, grpc = free_port(), free_port()
    view = open_recording(tmp_path / "local.rrd", mode="serve", web_port=web,
                          web_grpc_port=grpc)
    try:
        assert view.mode == "serve", view.notes
        assert view.web_url.startswith(f"http://127.0.0.1:{web}/?url=rerun%2Bhttp")
        with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10) as r:
            assert r.status == 200 and b"<html" in r.read().lower()
        # bound to loopback only (the viewer's own default is every interface)
        assert _listen_addresses(web) == {"127.0.0.1"}
        assert _listen_addresses(grpc) == {"127.0.0.1"}
        log_some(view.rec)
        view.rec.flush()
        # a late viewer gets what the server buffered: pull it into a file
        puller = RerunServer(tmp_path / "pulled.rrd", connect=view.url)
        puller.stop(tmp_path / "pulled.rrd", n=25)
        assert rows(tmp_path / "pulled.rrd")["/series/x"] == 25
    finally:
        view.close()
    assert view.process is not None and view.process.poll() is not None   # ours: stopped
    assert rows(tmp_path / "local.rrd")["/series/x"] == 25
