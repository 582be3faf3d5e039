"""Hub benchmark: 100 sondes at 10 Hz heard by 3 stations, through one local Mosquitto, into
2 hubs and into 1 hub.

The receptions are recorded first, through the real station: synthetic descents
(``ground.synthetic``: ``physics.trajectory`` flights of the default sonde released at
130 KIAS from ``--alt-min-m`` to ``--alt-max-m``, GPS errors, encoded as MAVLink 2 - one
system id per sonde; releases staggered over ``--stagger-s``), each station receiving them
through its own seeded radio (``protocol.impair``: 2-5 % loss, 50-200 ms latency with
jitter), decoded and tracked by a :class:`ground.station.Station`, whose
:class:`~ground.net.publish.StationFeed` gives the fix messages it would publish. 300
station-streams do not fit on two cores as 300 live stations, so a load generator
(:class:`ground.net.loadgen.Replayer`: one MQTT client per station, QoS 1, its fix
messages framed by itself to keep its own CPU small) replays the recorded fix messages into
the broker at their recorded pace, each stamped with the time it is sent. The hubs are
``chutewind hub`` processes (predictions on, every
``--predict-every-s`` of each sonde's data), started before the replay; each writes
``hub.json``.

Figures, per run (2 hubs, then 1 hub, the same receptions):

- latency: from a fix's sending (its ``rx_s``: the station's reception) to the end of its
  processing in the hub, for fixes that made a merged wind estimate (p50/p99/max, all hubs;
  target p99 <= 50 ms), and apart for the first seconds of estimates - the releases, each
  sonde's wind filter starting - and the rest (``latency_by_phase``);
- no fix lost at QoS 1: the replay's messages acknowledged by the broker, every hub's copies
  received, and the unique fixes merged by the owning hubs against the unique fixes sent;
- CPU per hub: its process time over the run's wall time (share of one core), its process
  time per copy read (``time.process_time``: far less sensitive to the machine's load than
  the latency; whole, and before the end's finishing of the sondes), and the fixes per second it merged and ran through the core - the unit of
  docs/network.md's multi-machine plan;
- what the machine's cores did during the replay (``cpu_during_replay``): the CPU seconds
  of the load generator, of Mosquitto and of each hub over the replay's wall time, and of
  each hub's child processes (``hub_workers_s``: its prediction worker and smoothing);
- that the latency was not bought by dropping products: per hub, how far its predictions
  were behind its fixes (``prediction_lag``: data time, sampled at every publication of a
  descending sonde's products; ``prediction_age``: the newest sonde prediction's age
  against the newest fix, which adds the time between predictions) and its prediction
  worker's CPU (``prediction_worker.cpu_s``, the whole run);
- baselines in the same run: the replay's own lateness against the recorded pace (how late
  this machine let it send), the machine's load average, and the CPU time the virtual
  machine's host took from it during the replay (``steal``, ``/proc/stat``), second by
  second beside each hub's p99 of that second (``seconds``: how many seconds went over
  the target, and how many of those lost at least a tenth of the two cores to the host).

Prints and writes JSON (default ``benchmarks/results/bench_hub.json``)::

    .venv/bin/python benchmarks/bench_hub.py [--sondes 100] [--rate-hz 10] [--window-s 90]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pickle
import platform
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from ground.net.loadgen import Recorded, Replayer, record
from ground.session import percentiles_ms
from ground.synthetic import FlightPlan, fly, mavlink_chunks
from physics.wind import LinearShear
from protocol.impair import ImpairmentParams, impair_stream
from protocol.links.base import Chunk
from protocol.links.spec import parse_mqtt
from tools.broker import Broker

REPO = Path(__file__).resolve().parent.parent
WIND = LinearShear(0.0, 3.0, -1.0, 0.004, 0.002)
#: The three stations' radios (loss, latency s, jitter s).
RADIOS = {"north": (0.02, 0.05, 0.01), "east": (0.03, 0.10, 0.02), "south": (0.05, 0.20, 0.05)}
T0_UTC_S = 1_750_000_000.0
LATENCY_TARGET_MS = 50.0
#: CPU seconds in one second of wall clock that the virtual machine's host took (``steal``)
#: from which that second counts as disturbed: a tenth of two cores.
STEAL_DISTURBED_CPU_S = 0.2
#: Seconds before a second that must also be undisturbed for it to count as left alone.
QUIET_BEFORE_S = 2


def flights(n: int, rate_hz: float, alt_min_m: float, alt_max_m: float, stagger_s: float,
            seed: int) -> list:
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        plan = FlightPlan(release_alt_msl_m=float(rng.uniform(alt_min_m, alt_max_m)),
                          heading_deg=float(rng.uniform(0, 360)), pre_release_s=10.0,
                          on_ground_s=10.0, rate_hz=rate_hz,
                          ref_lat_deg=35.0 + 0.01 * (k % 10), ref_lon_deg=-79.0 + 0.01 * (k // 10),
                          t_release_utc_s=T0_UTC_S + 10.0 + stagger_s * k / max(n - 1, 1))
        out.append(fly(plan, WIND, rng=np.random.default_rng(seed + k)))
    return out


def station_chunks(fls: list, seed: int, until_s: float) -> dict[str, list[Chunk]]:
    """Every station's received chunks (all sondes on one radio stream, MAVLink system ids),
    through its own impairment, up to ``until_s`` after T0."""
    per_sonde = [mavlink_chunks(f, system_id=k + 1, latency_s=0.0) for k, f in enumerate(fls)]
    packets = sorted(((c.rx_time_s, c.data) for s in per_sonde for c in s
                      if c.rx_time_s <= T0_UTC_S + until_s), key=lambda p: p[0])
    out = {}
    for i, (name, (loss, lat, jit)) in enumerate(RADIOS.items()):
        params = ImpairmentParams(loss=loss, latency_s=lat, jitter_s=jit, seed=seed + i)
        out[name] = [Chunk(d, t, f"radio-{name}") for t, d in impair_stream(params, packets)]
    return out


def start_hubs(url: str, k: int, folder: Path, predict_every_s: float
               ) -> list[tuple[subprocess.Popen, Path]]:
    hubs = []
    for i in range(k):
        d = folder / f"hub-{i + 1}"
        log = open(folder / f"hub-{i + 1}.log", "w")  # noqa: SIM115 - the child's
        p = subprocess.Popen([sys.executable, "-m", "tools.cli", "hub", "--broker", url,
                              "--name", f"hub-{i + 1}", "--flight-dir", str(d),
                              "--ground-msl", "0", "--predict-every-s", str(predict_every_s),
                              "--end-on-stdin-eof", "--progress-s", "2"],
                             stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=log,
                             text=True, cwd=REPO)
        hubs.append((p, d))
    deadline = time.monotonic() + 60
    for i, _ in enumerate(hubs):
        while "listening on" not in (folder / f"hub-{i + 1}.log").read_text():
            if time.monotonic() > deadline:
                raise RuntimeError(f"hub-{i + 1} did not start: see {folder}")
            time.sleep(0.1)
    return hubs


def process_cpu_s(pid: int) -> float:
    """A process's CPU time so far (user + system, s; Linux ``/proc/PID/stat``)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class StealSampler:
    """The CPU time this virtual machine's host took from it (Linux ``/proc/stat``, the
    ``cpu`` line's 8th value, ``steal``: time a virtual CPU wanted to run and the host ran
    something else), read every ``period_s`` in a thread from :meth:`start` to :meth:`stop`.
    On a machine without a host (or a kernel without the figure) it stays 0."""

    def __init__(self, period_s: float = 0.25) -> None:
        self.period_s = period_s
        self.samples: list[tuple[float, float]] = []      # (time.time(), CPU s stolen so far)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="steal", daemon=True)

    @staticmethod
    def stolen_s() -> float:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK") if len(fields) > 8 else 0.0

    def _run(self) -> None:
        while not self._stop.is_set():
            self.samples.append((time.time(), self.stolen_s()))
            self._stop.wait(self.period_s)

    def start(self) -> StealSampler:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()
        self.samples.append((time.time(), self.stolen_s()))

    def total_s(self) -> float:
        return self.samples[-1][1] - self.samples[0][1] if len(self.samples) > 1 else 0.0

    def per_second(self, t0_s: float, n: int) -> list[float]:
        """CPU s stolen in each of the ``n`` seconds from ``t0_s`` (time.time()),
        interpolated between the samples."""
        if len(self.samples) < 2:
            return [0.0] * n
        t, c = np.array(self.samples).T
        edges = np.interp(t0_s + np.arange(n + 1), t, c)
        return [round(float(x), 3) for x in np.diff(edges)]


def tail_of(per_hub_seconds: dict, seconds: list[int]) -> dict:
    """The latency tail over the samples of the given seconds (indices into a hub's
    ``latency_by_second``): their count, the share over the target, and the p99 bounded by
    the node's steps (``p99_at_most_ms``: the smallest step that at most 1 % of them
    exceed; None when more than 1 % exceed the largest)."""
    n_all = per_hub_seconds.get("n") or []
    over = per_hub_seconds.get("over_ms") or {}
    n = sum(n_all[i] for i in seconds)
    if not n or not over:
        return {"n": n, "over_target": None, "p99_at_most_ms": None}
    counts = {float(k): sum(v[i] for i in seconds) for k, v in over.items()}
    bound = next((s for s in sorted(counts) if counts[s] <= 0.01 * n), None)
    return {"n": n, "over_target": round(counts.get(LATENCY_TARGET_MS, math.nan) / n, 4),
            "p99_at_most_ms": bound}


def _tail(t: dict) -> str:
    if not t.get("n"):
        return "none"
    b = t["p99_at_most_ms"]
    return (f"{t['n']}, {100 * t['over_target']:.2f} %, "
            + (f"{b:g} ms" if b is not None else "over 1000 ms"))


def disturbed(per_hub_seconds: dict, steal: StealSampler) -> dict:
    """Per hub, its seconds whose p99 was over the target and how many of them the host took
    at least :data:`STEAL_DISTURBED_CPU_S` of CPU in, against the seconds so disturbed; and
    the latency tail (:func:`tail_of`) of the seconds the host left alone - it took less
    than that in the second and the :data:`QUIET_BEFORE_S` before it (a backlog drains
    after the burst that made it) - and of the others."""
    t0, p99 = per_hub_seconds.get("t0_unix_s"), per_hub_seconds.get("p99_ms") or []
    if t0 is None:
        return {"seconds": 0}
    st = steal.per_second(t0, len(p99))
    over = [i for i, v in enumerate(p99) if v is not None and v > LATENCY_TARGET_MS]
    dist = [i for i, v in enumerate(st) if v >= STEAL_DISTURBED_CPU_S]
    alone = [i for i in range(len(p99))
             if all(v < STEAL_DISTURBED_CPU_S for v in st[max(0, i - QUIET_BEFORE_S):i + 1])]
    rest = sorted(set(range(len(p99))) - set(alone))
    return {"seconds": len(p99), "seconds_over_target": len(over),
            "seconds_disturbed": len(dist),
            "seconds_over_target_disturbed": len(set(over) & set(dist)),
            "seconds_left_alone": len(alone),
            "left_alone": tail_of(per_hub_seconds, alone),
            "not_left_alone": tail_of(per_hub_seconds, rest),
            "stolen_cpu_s": st}


def children_cpu_s(pid: int) -> float:
    """The CPU time so far of a process's descendants (s): a hub's prediction worker and
    smoothing process (Linux ``/proc/PID/task/TID/children``)."""
    total = 0.0
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            kids = (task / "children").read_text().split()
        except OSError:
            continue
        for k in kids:
            try:
                total += process_cpu_s(int(k)) + children_cpu_s(int(k))
            except OSError:
                continue
    return total


def run(messages: list[Recorded], n_hubs: int, folder: Path, predict_every_s: float) -> dict:
    folder.mkdir(parents=True, exist_ok=True)
    broker = Broker(folder / "broker").start()
    url = f"{broker.url}/chutewind"
    try:
        hubs = start_hubs(url, n_hubs, folder, predict_every_s)
        time.sleep(1.0)                     # the hubs see each other (presence)
        rep = Replayer(parse_mqtt(url), sorted(RADIOS))
        if not rep.connect():
            raise RuntimeError("the load generator could not connect")
        load0 = os.getloadavg()[0]
        assert broker.proc is not None
        broker_cpu0, rep_cpu0 = process_cpu_s(broker.proc.pid), time.process_time()
        hub_cpu0 = [process_cpu_s(p.pid) for p, _ in hubs]
        kids_cpu0 = [children_cpu_s(p.pid) for p, _ in hubs]
        span_s = max(messages[-1].t_s - messages[0].t_s, 1e-9)
        print(f"  {n_hubs} hub(s): replaying {len(messages)} messages ({span_s:.0f} s, "
              f"{len(messages) / span_s:.0f} copies/s) ...", flush=True)
        steal = StealSampler().start()
        st = rep.run(messages, timeout_s=30.0)
        steal.stop()
        rep_cpu = time.process_time() - rep_cpu0
        replay_cpu = {"load_generator_s": round(rep_cpu, 2),
                      "broker_s": round(process_cpu_s(broker.proc.pid) - broker_cpu0, 2),
                      "hubs_s": [round(process_cpu_s(p.pid) - c, 2)
                                 for (p, _), c in zip(hubs, hub_cpu0, strict=True)],
                      "hub_workers_s": [round(children_cpu_s(p.pid) - c, 2)
                                        for (p, _), c in zip(hubs, kids_cpu0, strict=True)],
                      "wall_s": round(st.wall_s, 2), "load_avg_1min": os.getloadavg()[0],
                      "stolen_by_host_s": round(steal.total_s(), 2)}
        print(f"  replay done in {st.wall_s:.1f} s: sent {st.sent}, acked {st.acked}, lateness "
              f"p99 {percentiles_ms(st.lateness_s)['p99_ms']} ms; CPU meanwhile: load "
              f"generator {rep_cpu:.1f} s ({1e6 * rep_cpu / max(st.sent, 1):.0f} us per message), "
              f"mosquitto {replay_cpu['broker_s']:.1f} s, hubs "
              + ", ".join(f"{c:.1f} s (+{k:.1f} s in its prediction and smoothing "
                          "processes)" for c, k in zip(replay_cpu["hubs_s"],
                                                       replay_cpu["hub_workers_s"], strict=True))
              + f"; load average {os.getloadavg()[0]:.1f}; CPU taken by the host (steal) "
              f"{steal.total_s():.1f} s", flush=True)
        rep.close()
        for p, _ in hubs:
            p.stdin.close()                  # the hubs stop once the stations are offline
        stopped = []
        for p, _ in hubs:
            try:
                p.wait(300)
                stopped.append("stations_offline")
            except subprocess.TimeoutExpired:
                p.send_signal(signal.SIGTERM)         # products written, then exit
                try:
                    p.wait(300)
                    stopped.append("sigterm")
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
                    stopped.append("killed")
        recs = [json.loads((d / "hub.json").read_text()) if (d / "hub.json").is_file()
                else None for _, d in hubs]
        if None in recs:
            raise RuntimeError(f"a hub wrote no hub.json ({stopped}): see {folder}")
    finally:
        broker.stop()
    sent_fixes = {(m.topic.split("/")[2], round(json.loads(m.payload(0.0))["time_utc_s"] * 1e3))
                  for m in messages}
    merged = 0
    hub_rows = []
    for rec, (_, d) in zip(recs, hubs, strict=True):
        msgs = rec["messages"]
        owned = rec["sondes_owned"]
        fixes_here = 0
        for sonde in owned:
            s = json.loads((d / sonde / "summary.json").read_text())
            fixes_here += s["merge"]["fixes"]
        merged += fixes_here
        hub_rows.append({"hub": rec["hub"], "cpu_s": rec["cpu_s"], "wall_s": rec["wall_s"],
                         "cpu_fraction": rec["cpu_fraction"],
                         "copies_received": msgs.get("fixes_in", 0),
                         "cpu_finish_s": rec.get("cpu_finish_s"),
                         "cpu_us_per_copy": round(1e6 * rec["cpu_s"]
                                                  / max(msgs.get("fixes_in", 0), 1), 1),
                         "live_cpu_us_per_copy": round(
                             1e6 * (rec["cpu_s"] - rec.get("cpu_finish_s", 0.0))
                             / max(msgs.get("fixes_in", 0), 1), 1),
                         "sondes_owned": len(owned), "fixes_merged": fixes_here,
                         "fixes_per_s": round(fixes_here / max(st.wall_s, 1e-9), 1),
                         "latency": rec["latency"],
                         "latency_by_phase": rec.get("latency_by_phase"),
                         "latency_by_second": rec.get("latency_by_second"),
                         "seconds": disturbed(rec.get("latency_by_second") or {}, steal),
                         "latency_to_arrival": rec["latency_to_arrival"],
                         "takeovers": rec["takeovers"],
                         "disconnects": rec["connection"].get("disconnects", 0),
                         "parked": msgs.get("parked", 0),
                         "predictions_behind_max": rec["predictions_behind_max"],
                         "prediction_lag": rec.get("prediction_lag"),
                         "prediction_age": rec.get("prediction_age"),
                         "prediction_worker": rec.get("prediction_worker"),
                         "malformed": msgs.get("malformed", 0),
                         "late": msgs.get("late", 0), "redelivered": msgs.get("redelivered", 0)})
    p99s = [h["latency"]["p99_ms"] for h in hub_rows if h["latency"]["p99_ms"] is not None]
    return {
        "hubs": n_hubs, "replay": {"sent": st.sent, "acked": st.acked, "refused": st.refused,
                                   "wall_s": round(st.wall_s, 2),
                                   "lateness": percentiles_ms(st.lateness_s)},
        "cpu_during_replay": replay_cpu,
        "unique_fixes_sent": len(sent_fixes), "fixes_merged": merged,
        "every_copy_at_every_hub": all(h["copies_received"] == st.sent for h in hub_rows),
        "latency_worst_hub_p99_ms": max(p99s) if p99s else None,
        "latency_estimates": sum(h["latency"]["n"] for h in hub_rows), "per_hub": hub_rows, "load_avg_1min_at_start": load0,
        "load_avg_1min_at_end": os.getloadavg()[0],
    }


def verdict(res: dict) -> str:
    """One line on a run against the target: every fix merged and the worse hub's p99 within
    it; where the p99 is not, whether the seconds the host left alone were."""
    lost = res["unique_fixes_sent"] - res["fixes_merged"]
    if lost or res["replay"]["acked"] != res["replay"]["sent"]:
        return (f"MISSED: {lost} unique fixes not merged, "
                f"{res['replay']['sent'] - res['replay']['acked']} messages not acknowledged")
    worst = res["latency_worst_hub_p99_ms"]
    if worst is not None and worst <= LATENCY_TARGET_MS:
        return f"met: no fix lost, the worse hub's p99 {worst:.0f} ms"
    alone = [h["seconds"].get("left_alone") or {} for h in res["per_hub"]]
    bounds = [a.get("p99_at_most_ms") for a in alone if a.get("n")]
    within = bool(bounds) and all(b is not None and b <= LATENCY_TARGET_MS for b in bounds)
    return (f"MISSED: the worse hub's p99 {worst:.0f} ms; in the seconds the host left alone "
            + (f"within the target (p99 at most {max(bounds):g} ms)" if within else
               "over it too" if bounds else "none"))


def _s(pcts: dict | None, key: str) -> str:
    """A percentile of ``percentiles_ms`` in seconds, for printing."""
    v = (pcts or {}).get(key)
    return "-" if v is None else f"{v / 1e3:.1f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sondes", type=int, default=100)
    ap.add_argument("--rate-hz", type=float, default=10.0)
    ap.add_argument("--window-s", type=float, default=90.0,
                    help="seconds of the timeline replayed (from the first fixes)")
    ap.add_argument("--alt-min-m", type=float, default=300.0)
    ap.add_argument("--alt-max-m", type=float, default=900.0)
    ap.add_argument("--stagger-s", type=float, default=2.0,
                    help="releases spread over S s (default 2: the window is at the full load)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--predict-every-s", type=float, default=5.0,
                    help="the hubs' impact predictions, every S s of each sonde's data "
                         "(default 5: 100 sondes' predictions every second would be 100 a "
                         "second, about 0.3 s of a core per second alone)")
    ap.add_argument("--hubs", default="2,1", help="hub counts to run, in order")
    ap.add_argument("--no-cache", action="store_true",
                    help="record the receptions again (they are kept in the temp folder)")
    ap.add_argument("--json", default=str(REPO / "benchmarks" / "results" / "bench_hub.json"))
    args = ap.parse_args()
    t0 = time.perf_counter()
    key = "_".join(str(getattr(args, k)) for k in ("sondes", "rate_hz", "window_s",
                                                   "alt_min_m", "alt_max_m", "stagger_s",
                                                   "seed"))
    cache = Path(tempfile.gettempdir()) / f"chutewind_bench_hub_{key}.pickle"
    if cache.is_file() and not args.no_cache:
        messages = pickle.loads(cache.read_bytes())
        print(f"{len(messages)} recorded fix messages from {cache}", flush=True)
    else:
        fls = flights(args.sondes, args.rate_hz, args.alt_min_m, args.alt_max_m,
                      args.stagger_s, args.seed)
        chunks = station_chunks(fls, args.seed, args.window_s)
        messages = record(chunks, "chutewind", t0_s=T0_UTC_S)
        cache.write_bytes(pickle.dumps(messages))
        print(f"recorded {len(messages)} fix messages of {args.sondes} sondes by "
              f"{len(RADIOS)} stations ({sum(len(c) for c in chunks.values())} chunks) in "
              f"{time.perf_counter() - t0:.1f} s (kept in {cache})", flush=True)
    prep_s = time.perf_counter() - t0
    out = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                       "load_avg_1min": os.getloadavg()[0]},
           "settings": {k: getattr(args, k) for k in ("sondes", "rate_hz", "window_s",
                                                      "alt_min_m", "alt_max_m", "stagger_s",
                                                      "seed", "predict_every_s")},
           "messages": len(messages), "prep_s": round(prep_s, 1), "runs": []}
    with tempfile.TemporaryDirectory(prefix="bench_hub_") as tmp:
        for k in (int(x) for x in args.hubs.split(",")):
            res = run(messages, k, Path(tmp) / f"hubs{k}", args.predict_every_s)
            out["runs"].append(res)
            print(f"{k} hub(s): sent {res['replay']['sent']}, acked {res['replay']['acked']}; "
                  f"unique fixes {res['unique_fixes_sent']}, merged {res['fixes_merged']}; "
                  "latency p50/p99 " + ", ".join(
                      f"{h['hub']} {h['latency']['p50_ms']}/{h['latency']['p99_ms']} ms"
                      for h in res["per_hub"]) + f" (target p99 {LATENCY_TARGET_MS:g}); CPU "
                  + ", ".join(f"{h['hub']} {100 * (h['cpu_fraction'] or 0):.0f} % "
                              f"({h['cpu_us_per_copy']:.0f} us per copy, "
                              f"{h['live_cpu_us_per_copy']:.0f} before the finish)"
                              for h in res["per_hub"])
                  + f"; replay lateness p99 {res['replay']['lateness']['p99_ms']} ms", flush=True)
            first_s = res["per_hub"][0]["latency_by_phase"]["first_s"]
            print(f"  latency p99 in the first {first_s:g} s of merged estimates (the releases) "
                  "/ after: " + ", ".join(
                      f"{h['hub']} {h['latency_by_phase']['first']['p99_ms']}/"
                      f"{h['latency_by_phase']['after']['p99_ms']} ms" for h in res["per_hub"]),
                  flush=True)
            print(f"  seconds whose p99 was over {LATENCY_TARGET_MS:g} ms / of them with at "
                  f"least {STEAL_DISTURBED_CPU_S:g} CPU s taken by the host / seconds so "
                  "disturbed: " + ", ".join(
                      f"{h['hub']} {h['seconds'].get('seconds_over_target', 0)}/"
                      f"{h['seconds'].get('seconds_over_target_disturbed', 0)}/"
                      f"{h['seconds'].get('seconds_disturbed', 0)} of "
                      f"{h['seconds']['seconds']}" for h in res["per_hub"]), flush=True)
            print(f"  latency in the seconds the host left alone (and the {QUIET_BEFORE_S} "
                  "before them) / the others: fixes, share over the target, p99 at most: "
                  + ", ".join(f"{h['hub']} " + " / ".join(
                      _tail(h['seconds'].get(k) or {}) for k in ("left_alone", "not_left_alone"))
                      for h in res["per_hub"]), flush=True)
            print("  predictions behind the fixes (lag, data s, p50/p99; age of the newest "
                  "sonde prediction, p50/p99): " + ", ".join(
                      f"{h['hub']} {_s(h['prediction_lag'], 'p50_ms')}/"
                      f"{_s(h['prediction_lag'], 'p99_ms')} s, "
                      f"{_s(h['prediction_age'], 'p50_ms')}/{_s(h['prediction_age'], 'p99_ms')} s"
                      f" ({(h['prediction_worker'] or {}).get('cpu_s', 0):.1f} s CPU in its "
                      "worker)" for h in res["per_hub"]), flush=True)
            print(f"  {k} hub(s): {verdict(res)}", flush=True)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
