"""Security: what hostile input cannot do to the station.

- listeners bind loopback unless told otherwise (the link layer, and every socket a running
  ``chutewind ground`` holds, read from /proc);
- MAVLink 2 signing end to end: the real emulator signs (``run_sonde(signing_key=...)``), an
  attacker adds forged, unsigned and replayed frames, and the station with the key produces
  exactly the products of the genuine stream alone;
- a flood of garbage and of valid-looking frames from foreign system ids cannot take over
  the sonde's track, and the station's memory stays bounded (peak RSS, in a subprocess; the
  1-million-packet figure is benchmarks/bench_faults.py's);
- no input reaches eval, pickle or a shell: telemetry text full of shell and Python syntax
  comes out as data (behavioural), and no such call exists in the tree (static, by AST);
- file names from telemetry never become paths: hostile sonde ids make one safe file name
  component in the products folder, of bounded length.
"""

from __future__ import annotations

import ast
import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ground.products import FixesCsvWriter, build_summary, per_sonde_path, write_profiles
from ground.station import Station
from protocol.clock import VirtualClock
from protocol.links import open_link
from protocol.links.base import Chunk
from protocol.mavlink import MavlinkEncoder
from protocol.nmea import encode_event
from protocol.rawlog import read_rawlog
from protocol.telemetry import SondeEvent
from tests.support.loopback import scenario_with
from tests.support.peers import REPO, spawn, stop, wait_line

KEY = bytes.fromhex("5a" * 32)
WRONG_KEY = bytes.fromhex("a5" * 32)


# --- listeners ------------------------------------------------------------------------------
@pytest.mark.parametrize("spec, host", [
    ("udpin:0", "127.0.0.1"), ("udp:0", "127.0.0.1"), ("tcpin:0", "127.0.0.1"),
    ("udpin:127.0.0.1:0", "127.0.0.1"), ("udpin::0", "0.0.0.0"), ("tcpin::0", "0.0.0.0"),
])
def test_listeners_bind_loopback_unless_told(spec: str, host: str) -> None:
    with open_link(spec) as link:
        assert link.local_address[0] == host   # type: ignore[attr-defined]


def _socket_addresses(pid: int) -> list[tuple[str, str]]:
    """(protocol, local address) of every UDP socket and listening TCP socket of ``pid``."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    for proto in ("udp", "tcp", "udp6", "tcp6"):
        try:
            lines = Path(f"/proc/net/{proto}").read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            local, state, inode = f[1], f[3], f[9]
            if inode not in inodes or (proto.startswith("tcp") and state != "0A"):
                continue
            addr_hex = local.split(":")[0]
            if len(addr_hex) == 8:   # IPv4, little-endian
                addr = ".".join(str(int(addr_hex[i:i + 2], 16)) for i in (6, 4, 2, 0))
            else:
                addr = addr_hex
            out.append((proto, addr))
    return out


@pytest.mark.timeout(60)
def test_a_running_station_listens_on_loopback_only(tmp_path: Path) -> None:
    proc = spawn("ground", "--source", "udpin:0", "--flight-dir", str(tmp_path / "f"))
    try:
        wait_line(proc, r"listening on 127\.0\.0\.1:\d+")
        addrs = _socket_addresses(proc.pid)
    finally:
        stop(proc)
    assert addrs and all(a == "127.0.0.1" for _, a in addrs), addrs


# --- signing end to end ---------------------------------------------------------------------
def _signed_flight(tmp_path: Path) -> list[Chunk]:
    """The real emulator's signed MAVLink downlink (the default C-9 drop, virtual time)."""
    from firmware_sim.sonde import run_sonde

    sc = scenario_with("c9_10k", downlink={"baud": 57600})
    wire = tmp_path / "signed.rawlog"
    clock = VirtualClock()
    link = open_link(str(wire), clock=clock)
    try:
        run_sonde(sc, link, proto="mavlink", clock=clock, signing_key=KEY)
    finally:
        link.close()
    return [dataclasses.replace(c, peer="10.0.0.1:14550") for c in read_rawlog(wire)]


def _attacks(genuine: list[Chunk]) -> list[Chunk]:
    """Forged (wrong key), unsigned and replayed frames for sonde 1, spread over the flight:
    the forged and unsigned ones 2 km east of the sonde's true fix, from another host; the
    replays the genuine radio's own frames of 60 s before, sent again on its channel."""
    from protocol.mavlink import MavlinkDecoder

    dec = MavlinkDecoder(KEY, utc_now=None)
    fixes = [(c.rx_time_s, o) for c in genuine for o in dec.feed(c.data, c.rx_time_s)
             if hasattr(o, "lat_deg") and o.lat_deg is not None]
    forger = MavlinkEncoder(1, signing_key=WRONG_KEY, utc_now=lambda: 2.0e9)
    plain = MavlinkEncoder(1)
    out = []
    for rx, e in fixes[::5]:
        fake = dataclasses.replace(e, lon_deg=e.lon_deg + 0.022)
        out.append(Chunk(forger.encode_epoch(fake), rx + 0.01, "10.0.0.66:14550"))
        out.append(Chunk(plain.encode_epoch(fake), rx + 0.02, "10.0.0.66:14550"))
    by_time = [c for c in genuine]
    for c in by_time[::7]:
        if c.rx_time_s > by_time[0].rx_time_s + 60.0:
            old = min(by_time, key=lambda x: abs(x.rx_time_s - (c.rx_time_s - 60.0)))
            out.append(Chunk(old.data, c.rx_time_s + 0.03, c.peer))
    return out


def _run(chunks: list[Chunk], key: bytes | None) -> Station:
    st = Station(ground_msl_m=100.0, signing_key=key)
    st.feed_all(sorted(chunks, key=lambda c: c.rx_time_s))
    st.finish()
    return st


def test_signing_rejects_forged_unsigned_and_replayed_frames_end_to_end(tmp_path: Path
                                                                         ) -> None:
    genuine = _signed_flight(tmp_path)
    attack = _attacks(genuine)
    clean = _run(genuine, KEY)
    attacked = _run(genuine + attack, KEY)
    a, b = clean.sondes["1"], attacked.sondes["1"]
    assert list(attacked.sondes) == ["1"]
    # the same flight, to the bit: fixes, release, landing, profile
    assert a.track.counters["fixes"] == b.track.counters["fixes"] > 300
    assert a.track.release == b.track.release and a.track.landing == b.track.landing
    assert clean.profile("1") == attacked.profile("1")
    counts = {k: 0 for k in ("bad_signature", "unsigned_rejected", "replayed")}
    for stream in attacked.ingest.streams.values():
        c = stream.counters()
        for k in counts:
            counts[k] += c.get(k, 0)
    n = len(attack) // 3
    assert counts["bad_signature"] >= n and counts["unsigned_rejected"] >= n
    assert counts["replayed"] >= 20
    # and the test can fail: without the key the forged fixes reach the track
    open_ = _run(genuine + attack, None)
    assert open_.sondes["1"].track.counters["received"] > b.track.counters["received"]


# --- floods ---------------------------------------------------------------------------------
_FLOOD = r"""
import json, random, resource, sys
import numpy as np
sys.path.insert(0, {repo!r})
from ground.station import Station
from ground.synthetic import FlightPlan, fly, mavlink_chunks
from physics.wind import LinearShear
from protocol.links.base import Chunk
from protocol.mavlink import MavlinkEncoder
from protocol.epoch import Epoch
n = int(sys.argv[1])
rng = random.Random(1)
flight = fly(FlightPlan(release_alt_msl_m=700.0, pre_release_s=8.0, on_ground_s=12.0,
                        rate_hz=2.0), LinearShear(0.0, 3.0, -1.0, 0.01, 0.005),
             rng=np.random.default_rng(3))
victim = mavlink_chunks(flight, 1, peer="10.0.0.1:14550")
encs = {{s: MavlinkEncoder(s) for s in range(2, 256)}}
def rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
def flood(st, k, t0):
    t = t0
    for i in range(k):
        t += 1e-4
        r = rng.random()
        if r < 0.4:      # garbage from ever new hosts
            st.feed(Chunk(rng.randbytes(rng.randint(1, 300)), t,
                          f"10.{{i % 250}}.{{(i // 250) % 250}}.9:{{i % 60000}}"))
        else:            # valid frames, foreign system ids, random fixes and times
            sid = rng.randint(2, 255)
            e = Epoch(time_utc_s=1.75e9 + rng.uniform(-1e5, 1e5), fix_mode=3, fix_quality=1,
                      lat_deg=rng.uniform(-89, 89), lon_deg=rng.uniform(-179, 179),
                      alt_msl_m=rng.uniform(0, 30000), speed_ms=rng.uniform(0, 50),
                      course_deg=rng.uniform(0, 359), climb_ms=rng.uniform(-30, 5),
                      sats=9, hdop=1.0)
            st.feed(Chunk(encs[sid].encode_epoch(e), t, "10.0.0.66:14550"))
def run(k):
    st = Station(ground_msl_m=0.0)
    half = len(victim) // 2
    st.feed_all(victim[:half])
    flood(st, k, victim[half].rx_time_s - 1.0)
    st.feed_all(victim[half:])
    st.finish()
    s = st.sondes["1"]
    return st, {{"fixes": s.track.counters["fixes"], "release": repr(s.track.release),
               "landing": repr(s.track.landing), "profile": repr(st.profile("1")),
               "sondes": len(st.sondes), "streams": len(st.ingest.streams)}}
_, clean = run(0)
base = rss_mb()
_, small = run(n // 10)
mid = rss_mb()
_, big = run(n)
print(json.dumps({{"base_mb": base, "mid_mb": mid, "peak_mb": rss_mb(), "clean": clean,
                  "small": small, "big": big}}))
"""


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_flood_of_garbage_and_foreign_system_ids(tmp_path: Path) -> None:
    script = tmp_path / "flood.py"
    script.write_text(_FLOOD.format(repo=str(REPO)))
    proc = subprocess.run([sys.executable, str(script), "15000"], capture_output=True,
                          text=True, timeout=280, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    # the victim's track and profile are exactly those of the clean run
    for k in ("fixes", "release", "landing", "profile"):
        assert doc["big"][k] == doc["clean"][k] == doc["small"][k], k
    # bounded state: 64 streams at most; foreign system ids are sondes of their own (<= 255)
    assert doc["big"]["streams"] <= 64 and doc["big"]["sondes"] <= 256
    # memory: 10x the packets costs no more than a few MB more than 1x
    assert doc["peak_mb"] - doc["mid_mb"] < 25.0, doc


# --- no eval, pickle or shell -----------------------------------------------------------
HOSTILE = ("$(touch {p}) `touch {p}` ; touch {p} | __import__('os').system('touch {p}') "
           "{{{{7*7}}}} %s ../../../x")


def test_hostile_telemetry_text_stays_data(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)          # a command run here would leave ./pwned
    marker = tmp_path / "pwned"
    text = HOSTILE.format(p="pwned")
    sentence = encode_event(SondeEvent("7", "release", text, time_utc_s=1.75e9))
    mav = MavlinkEncoder(9).encode_event(SondeEvent("9", "other", text[:50]))
    st = Station(ground_msl_m=0.0)
    st.feed(Chunk(sentence, 1.0, "127.0.0.1:40001"))
    st.feed(Chunk(mav, 1.1, "127.0.0.1:40002"))
    st.finish()
    doc = build_summary(st)
    texts = [e["text"] for s in doc["sondes"] for e in s["events"]]
    assert text in texts and text[:50] in texts        # verbatim, as data
    out = tmp_path / "out"
    out.mkdir()
    write_profiles(st, out / "profile.csv")
    assert not marker.exists()
    assert sorted(p.parent for p in out.iterdir()) == [out] * len(list(out.iterdir()))


#: Calls that would turn input into code or commands (module.attribute or builtin names).
FORBIDDEN = {"eval", "exec", "pickle.load", "pickle.loads", "pickle.Unpickler", "marshal.load",
             "marshal.loads", "shelve.open", "os.system", "os.popen", "os.execv", "os.execl",
             "yaml.load", "dill.loads", "subprocess.getoutput", "subprocess.getstatusoutput"}


def _call_name(node: ast.Call) -> str:
    f = node.func
    parts = []
    while isinstance(f, ast.Attribute):
        parts.append(f.attr)
        f = f.value
    if isinstance(f, ast.Name):
        parts.append(f.id)
    return ".".join(reversed(parts))


def test_static_no_eval_pickle_or_shell_in_the_tree() -> None:
    offenders = []
    files = [p for d in ("physics", "protocol", "firmware_sim", "ground", "tools", "fuzz")
             for p in (REPO / d).rglob("*.py")]
    assert len(files) > 50
    for path in files:
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                if any(n.split(".")[0] in ("pickle", "marshal", "shelve", "dill") for n in names):
                    offenders.append(f"{path}:{node.lineno}: imports {names}")
            if not isinstance(node, ast.Call):
                continue
            name = _call_name(node)
            if name in FORBIDDEN or name.endswith(".__import__") or name == "__import__":
                offenders.append(f"{path}:{node.lineno}: {name}()")
            for kw in node.keywords:
                if kw.arg == "shell" and not (isinstance(kw.value, ast.Constant)
                                              and kw.value.value is False):
                    offenders.append(f"{path}:{node.lineno}: {name}(shell=...)")
    assert offenders == []


# --- file names from telemetry ----------------------------------------------------------
@pytest.mark.parametrize("sonde_id", [
    "../../etc/passwd", "/etc/cron.d/x", "..", ".", "", "a/b\\c", "nul\x00byte", "é" * 300,
    "x" * 5000, "~root/.ssh/authorized_keys", "profile.csv", "C:\\Windows\\system32",
])
def test_sonde_ids_never_become_paths(tmp_path: Path, sonde_id: str) -> None:
    p = per_sonde_path(tmp_path / "profile.csv", sonde_id)
    assert p.parent == tmp_path
    assert p.name.startswith("profile.") and p.name.endswith(".csv")
    assert len(p.name.encode()) <= 100 and "/" not in p.name and "\x00" not in p.name
    tag = p.name[len("profile."):-len(".csv")]
    assert tag not in ("", ".", "..")
    p.write_text("ok\n")                              # a name the file system takes
    assert p.read_text() == "ok\n"


def test_avaps_sonde_id_from_the_data_cannot_escape(tmp_path: Path, data_dir: Path) -> None:
    # a D-file whose sonde serial is a path (and one that is 600 characters long) flown
    # with a second sonde, so that per-sonde profiles are written: all inside the folder
    src = (data_dir / "dropsonde" / "D20240811_174332.7").read_bytes().decode("latin-1")
    serial = src.split("AVAPS-D", 2)[1].split()[2]
    # a serial that is a path is a damaged line to the decoder (not letters and digits):
    # no sonde is named by it
    path_id = src.replace(serial, "../../../../tmp/evil")
    st = Station(ground_msl_m=0.0)
    st.feed(Chunk(path_id.encode("latin-1"), 1.0, "a"))
    st.finish()
    assert not any("/" in sid or ".." in sid for sid in st.sondes)
    assert st.ingest.streams["a"].inner.decoder.counters["bad_sonde_id"] > 1000
    # a 600-character serial of letters is one: its products stay inside the folder
    evil = src.replace(serial, "e" * 600)
    st = Station(ground_msl_m=0.0)
    st.feed(Chunk(evil.encode("latin-1"), 1.0, "a"))
    st.feed(Chunk(src.encode("latin-1"), 2.0, "b"))
    st.finish()
    assert len(st.sondes) == 2
    out = tmp_path / "flight"
    out.mkdir()
    written = write_profiles(st, out / "profile.csv")
    assert len(written) == 3 and all(p.parent == out and p.exists() for p in written)
    w = FixesCsvWriter(out / "fixes.csv")
    w.close()
    assert {p.parent for p in out.rglob("*")} == {out}


def test_fuzz_target_for_flood_soak_is_bounded() -> None:
    # the fuzz harness's ingest soak: 64 streams of hostile bytes stay under its bound
    from fuzz.targets import SOAKS

    soak = SOAKS["ingest"]()
    rng = np.random.default_rng(2)
    for i in range(3000):
        soak(bytes(rng.integers(0, 256, int(rng.integers(1, 400)), dtype=np.uint8)) + bytes([i % 256]))
    assert soak.check() < soak.bound_bytes
