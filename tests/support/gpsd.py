"""Real gpsd peers for the interop tests: gpsfake replays and a live gpsd on a pty.

gpsd comes from Debian (``/usr/sbin/gpsd``), gpsfake from the gpsd-clients .deb unpacked by
``bash tools/install.sh --test`` into ``.cache/gpsd`` (wrapper ``.cache/gpsd/bin/gpsfake``,
see docs/dependencies.md). Missing peers fail the test with the install command: never a skip.
Every process started here is stopped here (context managers, timeouts).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import socket
import subprocess
import tempfile
import time
import tty
from collections.abc import Iterator
from pathlib import Path

import pytest

from protocol.epoch import Epoch
from protocol.nmea.decode import NmeaDecoder
from protocol.ports import free_port

REPO = Path(__file__).resolve().parents[2]
GPSFAKE = REPO / ".cache" / "gpsd" / "bin" / "gpsfake"
INSTALL_HINT = "run `bash tools/install.sh --test` (installs gpsd and unpacks gpsfake)"


def gpsd_binary() -> str:
    """Path of Debian's gpsd, or a test failure naming the install step."""
    path = shutil.which("gpsd") or ("/usr/sbin/gpsd" if os.access("/usr/sbin/gpsd", os.X_OK)
                                    else None)
    if path is None:
        pytest.fail(f"gpsd is not installed: {INSTALL_HINT}")
    return path


def gpsfake_binary() -> Path:
    """The gpsfake wrapper, or a test failure naming the install step."""
    gpsd_binary()
    if not os.access(GPSFAKE, os.X_OK):
        pytest.fail(f"gpsfake is not unpacked at {GPSFAKE}: {INSTALL_HINT}")
    return GPSFAKE


def parse_reports(text: str) -> tuple[list[str], list[dict]]:
    """gpsd/gpsfake output -> (echoed NMEA sentences, JSON reports), in order."""
    sentences, reports = [], []
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("{"):
            with contextlib.suppress(json.JSONDecodeError):
                reports.append(json.loads(line))
        elif line.startswith(("$", "!")):
            sentences.append(line)
    return sentences, reports


#: What gpsfake says when its own start-up lost a race on a loaded machine: its client
#: connected to gpsd's port before gpsd listened, or gpsd was too slow for gpsfake's fixed
#: 60 s test timeout (gps/fake.py). A replay is deterministic, so a second run cannot make a
#: wrong result right; it only gives gpsd the chance the first did not.
GPSFAKE_STARTUP_RACES = ("socket error", "Test timed out")
#: Runs of gpsfake before a start-up race counts as a failure.
GPSFAKE_ATTEMPTS = 3


def gpsfake_replay(log: Path | bytes, timeout_s: float = 120.0) -> tuple[list[str], list[dict]]:
    """Replay a log through gpsfake + gpsd once (``gpsfake -1 -p -q``), deterministically.

    ``log`` is a file or the bytes of one (written to a temporary ``.log``). Returns what
    gpsd echoed and reported, like the ``.log.chk`` files of gpsd's regression suite.
    A run that failed in gpsfake's own start-up (:data:`GPSFAKE_STARTUP_RACES`) is run again,
    up to :data:`GPSFAKE_ATTEMPTS` times; any other failure fails at once.
    """
    exe = gpsfake_binary()
    errors = []
    with tempfile.TemporaryDirectory(prefix="chutewind-gpsfake-") as tmp:
        if isinstance(log, bytes):
            path = Path(tmp) / "stream.log"
            path.write_bytes(log)
        else:
            path = Path(log)
        for _ in range(GPSFAKE_ATTEMPTS):
            cmd = [str(exe), "-1", "-p", "-q", "-P", str(free_port()), str(path)]
            # gpsfake names gpsd's control socket $TMPDIR/gpsfake-PID.sock and leaves it
            # behind: in our folder it goes with the folder
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s,
                                  cwd=tmp, check=False, env={**os.environ, "TMPDIR": tmp})
            if proc.returncode == 0:
                return parse_reports(proc.stdout)
            errors.append(f"gpsfake failed ({proc.returncode}): {proc.stderr[-1500:]}")
            if not any(race in proc.stderr for race in GPSFAKE_STARTUP_RACES):
                break
    pytest.fail(" / ".join(errors))


class LiveGpsd:
    """A gpsd daemon reading a pseudo-terminal we write to, and a JSON watch client.

    ``write(data)`` plays the receiver; ``reports(...)`` reads gpsd's JSON reports.
    Use as a context manager: the daemon is terminated and the pty closed on exit.
    """

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # before anything is written (docs/dependencies.md)
        self.device = os.ttyname(self.slave)
        self.port = free_port()
        self._tmp = tempfile.TemporaryDirectory(prefix="chutewind-gpsd-")
        control = os.path.join(self._tmp.name, "gpsd.sock")
        self.proc = subprocess.Popen(
            [gpsd_binary(), "-N", "-n", "-b", "-S", str(self.port), "-F", control,
             self.device],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        self.sock: socket.socket | None = None
        self._buf = b""

    def connect(self, timeout_s: float = 10.0) -> None:
        """Connect the watch client (gpsd takes a moment to listen)."""
        deadline = time.monotonic() + timeout_s
        while True:
            if self.proc.poll() is not None:
                err = self.proc.stderr.read().decode(errors="replace") if self.proc.stderr else ""
                pytest.fail(f"gpsd exited with {self.proc.returncode}: {err[-2000:]}")
            try:
                self.sock = socket.create_connection(("127.0.0.1", self.port), timeout=1.0)
                break
            except OSError:
                if time.monotonic() > deadline:
                    pytest.fail(f"gpsd did not listen on port {self.port}")
                time.sleep(0.05)
        self.sock.sendall(b'?WATCH={"enable":true,"json":true}\n')
        # gpsd flushes the device when it opens it: wait until it lists the device.
        got = self.reports(until=lambda r: any(x.get("class") == "DEVICES" for x in r),
                           timeout_s=timeout_s)
        if not any(x.get("class") == "DEVICES" for x in got):
            pytest.fail(f"gpsd did not report its device: {got}")

    def write(self, data: bytes) -> None:
        """Bytes from the 'receiver' into gpsd's serial device."""
        view = memoryview(data)
        while view:
            n = os.write(self.master, view)
            view = view[n:]

    def reports(self, until: callable, timeout_s: float = 10.0) -> list[dict]:
        """Read JSON reports until ``until(reports)`` is true or the timeout passes."""
        assert self.sock is not None, "connect() first"
        out: list[dict] = []
        deadline = time.monotonic() + timeout_s
        while not until(out) and time.monotonic() < deadline:
            self.sock.settimeout(max(0.05, deadline - time.monotonic()))
            try:
                chunk = self.sock.recv(65536)
            except TimeoutError:
                break
            if not chunk:
                break
            self._buf += chunk
            *lines, self._buf = self._buf.split(b"\n")
            for line in lines:
                with contextlib.suppress(json.JSONDecodeError, UnicodeDecodeError):
                    out.append(json.loads(line))
        return out

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        if self.proc.stderr is not None:
            self.proc.stderr.close()
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        self._tmp.cleanup()

    def __enter__(self) -> LiveGpsd:
        try:
            self.connect()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@contextlib.contextmanager
def live_gpsd() -> Iterator[LiveGpsd]:
    """``with live_gpsd() as g: g.write(...); g.reports(...)``."""
    g = LiveGpsd()
    with g:
        yield g


def read_log(path: Path) -> bytes:
    """A gpsd test log without its ``#`` comment lines (gpsfake's log format)."""
    return b"".join(line for line in path.read_bytes().splitlines(keepends=True)
                    if not line.startswith(b"#"))


def decode_log(path: Path) -> tuple[NmeaDecoder, list[Epoch]]:
    dec = NmeaDecoder(source=path.stem)
    out = dec.feed(read_log(path)) + dec.flush()
    return dec, [e for e in out if isinstance(e, Epoch)]


def chk_sentences_and_fixes(path: Path) -> tuple[int, dict[str, dict]]:
    """(sentences gpsd echoed, gpsd's final TPV with a fix for each reported time)."""
    echoed, fixes = 0, {}
    for line in path.read_text().splitlines():
        if line.startswith("$"):
            echoed += 1
        elif line.startswith("{"):
            rep = json.loads(line)
            if rep.get("class") == "TPV" and "time" in rep and rep.get("mode", 0) >= 2:
                fixes[rep["time"]] = rep
    return echoed, fixes
