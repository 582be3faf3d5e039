"""A GPS receiver model: the truth plus the errors real receivers make, printed as NMEA.

Error model (per epoch ``k``, ``dt = 1 / rate_hz``), in local east/north/up metres:

- **Slowly wandering position error**: a first-order Gauss-Markov (Ornstein-Uhlenbeck)
  process per axis, ``x_k = phi x_{k-1} + sigma sqrt(1 - phi^2) w_k``, ``phi = exp(-dt/tau)``,
  stationary standard deviation ``sigma_h_m`` per horizontal axis and ``sigma_v_m``
  vertically, started from its stationary distribution. Stand-alone L1 receivers' position
  errors are strongly autocorrelated and an Ornstein-Uhlenbeck process fits them far better
  than white noise (Soundy et al., "Comparison of enhanced noise model performance based on
  analysis of civilian GPS data", Sensors 20(21) 6050, 2020; first-order Gauss-Markov GPS
  errors for sensor simulation: Rankin, "GPS and differential GPS: an error model for sensor
  simulation", IEEE PLANS 1994). Defaults: 1.5 m horizontal per axis (1.8 m CEP, inside the
  u-blox M8 datasheet's 2.5 m CEP), 3 m vertical (twice, as usual for GPS's VDOP/HDOP), tau =
  100 s (correlation times of tens to hundreds of seconds).
- **White position noise** ``white_h_m`` / ``white_v_m`` per epoch (receiver jitter).
- **Doppler velocity noise** ``vel_sigma_ms`` per horizontal axis and ``vel_sigma_v_ms``
  vertically, white (u-blox M8 datasheet: velocity accuracy 0.05 m/s; the vertical default,
  0.08 m/s, is that times the VDOP/HDOP ratio of the defaults, 1.4/0.9). NMEA carries the
  horizontal speed and course only; UBX NAV-PVT carries the vertical velocity too. The
  vertical innovations are a stream of their own (seed ``[seed, 1]``), so adding them left
  every NMEA flight of a seed unchanged.
- **Degraded periods** ``(start, duration, factor)``: all errors and the DOPs times
  ``factor``, ``degraded_sats`` satellites used.
- **Time to first fix** ``ttff_s`` after power-on (``inf``: never) and **dropouts** (windows
  without a fix): the receiver keeps printing its sentences with a void fix (GGA quality 0,
  RMC status V), as real receivers do; the time fields are empty until ``time_after_s``.

The epochs are quantised exactly as they are printed: in NMEA the bytes are
:func:`protocol.nmea.encode_epoch`'s, and :func:`quantised` gives the very Epoch a decoder
reads back (:func:`protocol.nmea.quantise_epoch`); in UBX (``protocol = "ubx"``) a NAV-PVT
per epoch (:func:`protocol.ubx.encode.encode_nav_pvt`, read back by
:func:`~protocol.ubx.encode.quantise_nav_pvt`) with the receiver's accuracy estimates:
``hAcc`` the horizontal error's radial RMS (sqrt(2) x the per-axis std of the slow and
white errors), ``vAcc`` the vertical std, ``sAcc`` the per-axis velocity std, each times
the degradation factor - the model's own statistics, so the promise is kept by
construction. A u-blox receiver powers on printing NMEA; ``protocol = "ubx"`` means it
understands UBX-CFG and switches to NAV-PVT when the firmware configures it
(:mod:`firmware_sim.gps_source`).

Pure core: :func:`step` is ``(state, params, chart, truth sample, innovations) -> (state,
Epoch)``; the innovations are standard normals from :func:`innovations` (seeded).
:class:`ReceiverRun` computes the same thing vectorised over a whole flight (what the emulator
uses) and renders the sentences lazily.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from firmware_sim.tables import TableReader
from physics.geodesy import LocalChart
from protocol.epoch import FIX_MODE_3D, FIX_MODE_NONE, Epoch
from protocol.nmea import encode_epoch, quantise_epoch
from protocol.ubx.encode import encode_nav_pvt, itow_ms, quantise_nav_pvt

RATES_HZ = (1, 2, 4, 5, 10)
#: What the receiver speaks: plain NMEA, or a u-blox that also takes UBX-CFG and prints UBX.
PROTOCOLS = ("nmea", "ubx")
#: Output formats of one epoch.
FORMAT_NMEA, FORMAT_UBX = "nmea", "ubx"
BAUDS = (4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)
SENTENCES = ("GGA", "RMC", "VTG", "GSA", "GSV", "ZDA")
#: Columns of the innovations array: GM e/n/u, white position e/n/u, velocity e/n.
N_INNOVATIONS = 8


@dataclass(frozen=True)
class ReceiverParams:
    """The receiver's configuration (scenario ``[receiver]``; module docstring for the
    error model). Dropout and degraded windows are in seconds after the release."""

    rate_hz: int = 1
    baud: int = 9600
    sentences: tuple[str, ...] = ("RMC", "VTG", "GGA", "GSA")
    talker: str = "GN"
    sigma_h_m: float = 1.5
    sigma_v_m: float = 3.0
    tau_s: float = 100.0
    white_h_m: float = 0.2
    white_v_m: float = 0.4
    vel_sigma_ms: float = 0.05
    vel_sigma_v_ms: float = 0.08
    ttff_s: float = 30.0
    time_after_s: float = 1.0
    sats: int = 10
    hdop: float = 0.9
    vdop: float = 1.4
    geoid_sep_m: float | None = None
    output_delay_s: float = 0.04
    tx_buffer_bytes: int = 2048
    dropouts: tuple[tuple[float, float], ...] = ()
    degraded: tuple[tuple[float, float, float], ...] = ()
    degraded_sats: int = 5
    seed: int = 0
    protocol: str = "nmea"

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz


def receiver_params(r: TableReader) -> ReceiverParams:
    """:class:`ReceiverParams` from a scenario's ``[receiver]`` table (errors name the key)."""
    d = ReceiverParams()
    rate = r.integer("rate_hz", d.rate_hz, choices=RATES_HZ)
    baud = r.integer("baud", d.baud, choices=BAUDS)
    sentences = r.raw("sentences", list(d.sentences))
    if (not isinstance(sentences, list) or not sentences
            or not all(isinstance(s, str) and s.upper() in SENTENCES for s in sentences)):
        raise r.fail("sentences", f"must be a list drawn from {', '.join(SENTENCES)}",
                     sentences)
    kinds = tuple(dict.fromkeys(s.upper() for s in sentences))
    if "GGA" not in kinds and "RMC" not in kinds:
        raise r.fail("sentences", "needs GGA or RMC (a fix)", sentences)
    talker = r.string("talker", d.talker)
    if len(talker) != 2 or not talker.isascii() or not talker.isalpha():
        raise r.fail("talker", "must be two letters (GP, GN, GL, GA...)", talker)
    p = ReceiverParams(
        rate_hz=rate, baud=baud, sentences=kinds, talker=talker.upper(),
        sigma_h_m=r.number("sigma_h_m", d.sigma_h_m, lo=0.0, hi=100.0),
        sigma_v_m=r.number("sigma_v_m", d.sigma_v_m, lo=0.0, hi=200.0),
        tau_s=r.number("tau_s", d.tau_s, lo=1.0, hi=100000.0),
        white_h_m=r.number("white_h_m", d.white_h_m, lo=0.0, hi=50.0),
        white_v_m=r.number("white_v_m", d.white_v_m, lo=0.0, hi=100.0),
        vel_sigma_ms=r.number("vel_sigma_ms", d.vel_sigma_ms, lo=0.0, hi=10.0),
        vel_sigma_v_ms=r.number("vel_sigma_v_ms", d.vel_sigma_v_ms, lo=0.0, hi=10.0),
        ttff_s=r.number("ttff_s", d.ttff_s, lo=0.0, hi=7200.0, allow_inf=True),
        time_after_s=r.number("time_after_s", d.time_after_s, lo=0.0, hi=7200.0),
        sats=r.integer("sats", d.sats, lo=4, hi=40),
        hdop=r.number("hdop", d.hdop, lo=0.5, hi=50.0),
        vdop=r.number("vdop", d.vdop, lo=0.5, hi=50.0),
        geoid_sep_m=r.number("geoid_sep_m", None, lo=-120.0, hi=100.0),
        output_delay_s=r.number("output_delay_s", d.output_delay_s, lo=0.0, hi=0.5),
        tx_buffer_bytes=r.integer("tx_buffer_bytes", d.tx_buffer_bytes, lo=128, hi=65536),
        dropouts=tuple((s, du) for s, du in r.windows("dropouts")),  # type: ignore[misc]
        degraded=r.windows("degraded", extra=("factor",)),  # type: ignore[arg-type]
        degraded_sats=r.integer("degraded_sats", d.degraded_sats, lo=3, hi=40),
        seed=r.integer("seed", d.seed, lo=0, hi=2**63 - 1),
        protocol=r.string("protocol", d.protocol, choices=PROTOCOLS),
    )
    for i, (_s, _du, factor) in enumerate(p.degraded):
        if not 1.0 <= factor <= 100.0:
            raise r.fail(f"degraded[{i}].factor", "must be 1-100", factor)
    r.finish()
    return p


def innovations(seed: int, n: int) -> NDArray[np.float64]:
    """The (n, 8) standard-normal innovations of ``n`` epochs for ``seed``."""
    return np.random.default_rng(seed).standard_normal((n, N_INNOVATIONS))


def vertical_innovations(seed: int, n: int) -> NDArray[np.float64]:
    """The ``n`` standard normals of the vertical velocity noise (a stream of its own)."""
    return np.random.default_rng([seed, 1]).standard_normal(n)


# --- the pure step ------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class ReceiverState:
    """The receiver's memory between epochs: the epoch index and the Gauss-Markov error (m)."""

    k: int
    err_m: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class TruthSample:
    """What the antenna experiences at one epoch: sim time (s since power-on), UTC (POSIX s),
    time since release (s), true position (east, north, alt MSL) and velocity (m, m/s)."""

    t_s: float
    utc_s: float
    t_rel_s: float
    pos_m: tuple[float, float, float]
    vel_ms: tuple[float, float, float]


def _sigmas(p: ReceiverParams) -> NDArray[np.float64]:
    return np.array([p.sigma_h_m, p.sigma_h_m, p.sigma_v_m])


def initial_state(params: ReceiverParams, w0: NDArray[np.float64]) -> ReceiverState:
    """The state before the first epoch: the GM error drawn from its stationary law."""
    e = _sigmas(params) * np.asarray(w0[:3])
    return ReceiverState(-1, (float(e[0]), float(e[1]), float(e[2])))


def _in(windows: tuple[tuple[float, ...], ...], t: float) -> tuple[float, ...] | None:
    for w in windows:
        if w[0] <= t < w[0] + w[1]:
            return w
    return None


def step(state: ReceiverState, params: ReceiverParams, chart: LocalChart, truth: TruthSample,
         w: NDArray[np.float64], wv: float = 0.0) -> tuple[ReceiverState, Epoch]:
    """One epoch: advance the error processes with innovations ``w`` (8,), observe ``truth``
    (``wv``: the standard normal of the vertical velocity noise, from
    :func:`vertical_innovations`).

    The first call (``state.k == -1``) keeps the stationary initial error (its innovation is
    the one :func:`initial_state` used). Returns the new state and the unquantised Epoch.
    """
    phi = math.exp(-params.dt_s / params.tau_s)
    sig = _sigmas(params)
    if state.k < 0:
        err = np.array(state.err_m)
    else:
        err = phi * np.array(state.err_m) + sig * math.sqrt(1.0 - phi * phi) * w[:3]
    new = ReceiverState(state.k + 1, (float(err[0]), float(err[1]), float(err[2])))
    return new, _observe(params, chart, truth, err, w, wv)


def _fix_state(params: ReceiverParams, t_s: float, t_rel_s: float
               ) -> tuple[bool, float, int]:
    """(has fix, error/DOP factor, satellites used) at sim time ``t_s``."""
    fix = t_s >= params.ttff_s and _in(params.dropouts, t_rel_s) is None
    deg = _in(params.degraded, t_rel_s)
    if deg is None:
        return fix, 1.0, params.sats
    return fix, deg[2], min(params.degraded_sats, params.sats)


def _no_fix_sats(params: ReceiverParams, t_s: float) -> int:
    if t_s < params.ttff_s:  # acquiring: a few satellites tracked, not enough for a fix
        return 0 if math.isinf(params.ttff_s) else int(min(3.0, 3.0 * t_s / params.ttff_s))
    return 2  # a dropout: signals lost


def accuracies(params: ReceiverParams, factor: float) -> tuple[float, float, float]:
    """The receiver's (hAcc, vAcc, sAcc) in m, m, m/s: its own error statistics (module
    docstring) times the degradation ``factor``."""
    h = math.sqrt(2.0 * (params.sigma_h_m ** 2 + params.white_h_m ** 2))
    v = math.hypot(params.sigma_v_m, params.white_v_m)
    return factor * h, factor * v, factor * params.vel_sigma_ms


def _observe(params: ReceiverParams, chart: LocalChart, truth: TruthSample,
             err: NDArray[np.float64], w: NDArray[np.float64], wv: float) -> Epoch:
    fix, factor, sats = _fix_state(params, truth.t_s, truth.t_rel_s)
    utc = truth.utc_s if truth.t_s >= params.time_after_s else None
    if not fix:
        return Epoch(time_utc_s=utc, fix_mode=FIX_MODE_NONE, fix_quality=0,
                     sats=_no_fix_sats(params, truth.t_s))
    white = np.array([params.white_h_m, params.white_h_m, params.white_v_m]) * w[3:6]
    e, n, u = (np.asarray(truth.pos_m) + factor * (err + white)).tolist()
    ve = truth.vel_ms[0] + factor * params.vel_sigma_ms * float(w[6])
    vn = truth.vel_ms[1] + factor * params.vel_sigma_ms * float(w[7])
    climb = truth.vel_ms[2] + factor * params.vel_sigma_v_ms * float(wv)
    lat, lon = chart.to_geodetic(e, n)
    hdop, vdop = params.hdop * factor, params.vdop * factor
    h_acc, v_acc, s_acc = accuracies(params, factor)
    return Epoch(time_utc_s=utc, fix_mode=FIX_MODE_3D, fix_quality=1, lat_deg=float(lat),
                 lon_deg=float(lon), alt_msl_m=u, geoid_sep_m=params.geoid_sep_m,
                 speed_ms=float(np.hypot(ve, vn)),
                 course_deg=float(np.degrees(np.arctan2(ve, vn)) % 360.0), climb_ms=climb,
                 sats=sats, hdop=hdop, vdop=vdop, pdop=math.hypot(hdop, vdop),
                 h_acc_m=h_acc, v_acc_m=v_acc, vel_acc_ms=s_acc)


def quantised(epoch: Epoch, params: ReceiverParams, fmt: str = FORMAT_NMEA,
              utc_s: float | None = None) -> Epoch:
    """The epoch exactly as a decoder reads the receiver's output back: its NMEA sentences,
    or (``fmt="ubx"``) its NAV-PVT, whose time of week comes from ``utc_s`` (the receiver's
    clock, known before the time fields are valid)."""
    if fmt == FORMAT_UBX:
        return quantise_nav_pvt(epoch, itow_ms(utc_s if utc_s is not None
                                               else epoch.time_utc_s or 0.0),
                                head_acc_deg=_head_acc_deg(epoch))
    return quantise_epoch(epoch, params.sentences)


def _head_acc_deg(epoch: Epoch) -> float | None:
    """The heading accuracy a receiver prints: the angle the velocity noise subtends."""
    if epoch.vel_acc_ms is None or not epoch.speed_ms:
        return None
    return math.degrees(math.atan2(epoch.vel_acc_ms, epoch.speed_ms))


def satellites(n_used: int, utc_s: float | None
               ) -> list[tuple[int, float | None, float | None, float | None]]:
    """A plausible sky for GSV: ``n_used`` satellites with signal and two more without.

    Elevations and azimuths are fixed per PRN and rotate slowly (a cosmetic model: GSV
    carries no navigation information the station uses)."""
    t = 0.0 if utc_s is None else utc_s
    out = []
    for i in range(n_used + 2):
        prn = 2 + 3 * i
        elev = 10.0 + (37.0 * prn) % 75.0
        az = (97.0 * prn + t / 240.0) % 360.0
        snr = None if i >= n_used else 28.0 + (prn * 7) % 20
        out.append((prn, elev, az, snr))
    return out


# --- the whole flight, vectorised ------------------------------------------------------------------
@dataclass
class ReceiverRun:
    """The receiver over a whole run, vectorised: epochs ``k = 0..n-1`` at sim times
    ``t_s[k]`` (on the UTC grid of ``1 / rate_hz``), the same values as iterating
    :func:`step`. Sentences are rendered on demand (:meth:`lines`)."""

    params: ReceiverParams
    chart: LocalChart
    t_s: NDArray[np.float64]
    utc_s: NDArray[np.float64]
    t_rel_s: NDArray[np.float64]
    pos_m: NDArray[np.float64]
    vel_ms: NDArray[np.float64]
    w: NDArray[np.float64]
    wv: NDArray[np.float64]
    err_m: NDArray[np.float64] = field(init=False)

    def __post_init__(self) -> None:
        p = self.params
        n = self.t_s.size
        sig = _sigmas(p)
        phi = math.exp(-p.dt_s / p.tau_s)
        err = np.empty((n, 3))
        if n:
            err[0] = sig * self.w[0, :3]
            if n > 1:
                q = sig * math.sqrt(1.0 - phi * phi)
                for j in range(3):
                    err[1:, j] = _ar1(float(err[0, j]), phi, float(q[j]), self.w[1:, j])
        self.err_m = err
        self._measure()

    def _measure(self) -> None:
        """Every epoch's observation at once (the same arithmetic as :func:`_observe`)."""
        p = self.params
        n = self.t_s.size
        fix = np.ones(n, dtype=bool)
        factor = np.ones(n)
        sats = np.full(n, p.sats, dtype=np.int64)
        fix &= self.t_s >= p.ttff_s
        for start, dur in p.dropouts:
            fix &= ~((self.t_rel_s >= start) & (self.t_rel_s < start + dur))
        for start, dur, f in reversed(p.degraded):  # the first window wins, as _in()
            inside = (self.t_rel_s >= start) & (self.t_rel_s < start + dur)
            factor[inside] = f
            sats[inside] = min(p.degraded_sats, p.sats)
        white = np.array([p.white_h_m, p.white_h_m, p.white_v_m]) * self.w[:, 3:6]
        meas = self.pos_m + factor[:, None] * (self.err_m + white)
        lat, lon = self.chart.to_geodetic(meas[:, 0], meas[:, 1])
        ve = self.vel_ms[:, 0] + factor * p.vel_sigma_ms * self.w[:, 6]
        vn = self.vel_ms[:, 1] + factor * p.vel_sigma_ms * self.w[:, 7]
        course = np.degrees(np.arctan2(ve, vn)) % 360.0
        climb = self.vel_ms[:, 2] + factor * p.vel_sigma_v_ms * self.wv
        self._cols = (fix.tolist(), factor.tolist(), sats.tolist(), lat.tolist(),
                      lon.tolist(), meas[:, 2].tolist(), np.hypot(ve, vn).tolist(),
                      course.tolist(), self.utc_s.tolist(), self.t_s.tolist(),
                      climb.tolist())

    @classmethod
    def for_truth(cls, params: ReceiverParams, truth: object, t_end_s: float) -> ReceiverRun:
        """Epochs from power-on to sim time ``t_end_s`` for a :class:`~firmware_sim.world.Truth`."""
        from firmware_sim.world import Truth

        assert isinstance(truth, Truth)
        rate = params.rate_hz
        k0 = math.ceil(truth.utc0_s * rate - 1e-9)
        k1 = math.floor((truth.utc0_s + t_end_s) * rate + 1e-9)
        ks = np.arange(k0, k1 + 1, dtype=np.int64)
        utc = ks / rate
        t = utc - truth.utc0_s
        pos, vel = truth.sample(t)
        return cls(params, truth.chart, t, utc, t - truth.release_t_s, pos, vel,
                   innovations(params.seed, ks.size),
                   vertical_innovations(params.seed, ks.size))

    def __len__(self) -> int:
        return int(self.t_s.size)

    def truth_sample(self, k: int) -> TruthSample:
        return TruthSample(float(self.t_s[k]), float(self.utc_s[k]), float(self.t_rel_s[k]),
                           tuple(self.pos_m[k].tolist()),  # type: ignore[arg-type]
                           tuple(self.vel_ms[k].tolist()))  # type: ignore[arg-type]

    def epoch(self, k: int) -> Epoch:
        """The unquantised epoch ``k`` (equal to :func:`step`'s, see the tests)."""
        p = self.params
        fix, factor, sats, lat, lon, alt, speed, course, utc, t, climb = (
            c[k] for c in self._cols)
        utc_out = utc if t >= p.time_after_s else None
        if not fix:
            return Epoch(time_utc_s=utc_out, fix_mode=FIX_MODE_NONE, fix_quality=0,
                         sats=_no_fix_sats(p, t))
        hdop, vdop = p.hdop * factor, p.vdop * factor
        h_acc, v_acc, s_acc = accuracies(p, factor)
        return Epoch(time_utc_s=utc_out, fix_mode=FIX_MODE_3D, fix_quality=1, lat_deg=lat,
                     lon_deg=lon, alt_msl_m=alt, geoid_sep_m=p.geoid_sep_m, speed_ms=speed,
                     course_deg=course, climb_ms=climb, sats=sats, hdop=hdop, vdop=vdop,
                     pdop=math.hypot(hdop, vdop), h_acc_m=h_acc, v_acc_m=v_acc,
                     vel_acc_ms=s_acc)

    def lines(self, k: int, fmt: str = FORMAT_NMEA) -> list[bytes]:
        """Epoch ``k`` as the receiver prints it: its NMEA sentences (each with CR LF), or
        (``fmt="ubx"``) one NAV-PVT frame."""
        ep = self.epoch(k)
        p = self.params
        if fmt == FORMAT_UBX:
            return [encode_nav_pvt(ep, itow_ms(float(self.utc_s[k])),
                                   head_acc_deg=_head_acc_deg(ep))]
        if "GSV" in p.sentences:
            return encode_epoch(ep, p.sentences, p.talker, satellites(ep.sats or 0,
                                                                      ep.time_utc_s))
        return encode_epoch(ep, p.sentences, p.talker)

    def quantised(self, k: int, fmt: str = FORMAT_NMEA) -> Epoch:
        """Epoch ``k`` as a decoder reads it back (:func:`quantised`)."""
        return quantised(self.epoch(k), self.params, fmt, float(self.utc_s[k]))

    def offer_time_s(self, k: int) -> float:
        """When epoch ``k``'s sentences enter the receiver's UART buffer (sim s)."""
        return float(self.t_s[k]) + self.params.output_delay_s


def _ar1(x0: float, phi: float, q: float, w: NDArray[np.float64]) -> list[float]:
    """``x_k = phi x_(k-1) + q w_k`` for k = 1..len(w) from ``x_0 = x0``: the first-order
    Gauss-Markov recursion of :func:`step`, in its arithmetic (so the run and the stepped
    receiver agree to the bit). A Python loop, not ``scipy.signal.lfilter``: importing
    scipy.signal costs 1.2-2.4 s (scipy 1.17, measured), which every start of
    ``chutewind sonde`` would pay for a recursion of 0.3 ms a thousand epochs; the same
    floats as lfilter([q], [1, -phi], w, zi=[phi x0]) (checked on 20,000 steps)."""
    out = []
    x = x0
    for wk in w.tolist():
        x = phi * x + q * wk
        out.append(x)
    return out


# --- the u-blox receiver's configuration ----------------------------------------------------------
@dataclass(frozen=True, slots=True)
class ReceiverConfig:
    """What a u-blox receiver (``protocol = "ubx"``) was told over UBX-CFG, as it applies to
    UART1. It powers on as u-blox ships it: NMEA and UBX output enabled, no UBX message
    scheduled, so it prints NMEA; ``CFG-MSG`` NAV-PVT and ``CFG-PRT`` (UBX only) make it
    print NAV-PVT instead."""

    out_nmea: bool = True
    out_ubx: bool = True
    nav_pvt_rate: int = 0
    dyn_model: int = 0  # 0 portable (the factory default)

    def formats(self) -> tuple[str, ...]:
        """The outputs of one epoch, in the order the receiver prints them."""
        out = []
        if self.out_ubx and self.nav_pvt_rate:
            out.append(FORMAT_UBX)
        if self.out_nmea:
            out.append(FORMAT_NMEA)
        return tuple(out)


def apply_command(config: ReceiverConfig, identity: str, values: dict[str, int],
                  params: ReceiverParams) -> tuple[ReceiverConfig, bool | None]:
    """The receiver's answer to one UBX command (``identity`` and raw ``values`` as
    :func:`protocol.ubx.layouts.layout` unpacks them): ``(new config, True for ACK-ACK /
    False for ACK-NAK / None for a message it does not answer)``.

    The model computes its epochs at the scenario's rate and baud, so a CFG-RATE or CFG-PRT
    asking for another one is refused (NAK) rather than silently ignored.
    """
    import dataclasses

    if identity == "CFG-PRT":
        if values.get("portID") != 1:
            return config, True  # another port: nothing this UART prints changes
        if values.get("baudRate") != params.baud:
            return config, False
        return dataclasses.replace(config, out_nmea=bool(values.get("outNMEA")),
                                   out_ubx=bool(values.get("outUBX"))), True
    if identity == "CFG-RATE":
        ok = values.get("measRate") == round(1000 / params.rate_hz) and values.get(
            "navRate") == 1
        return config, ok
    if identity == "CFG-MSG":
        if (values.get("msgClass"), values.get("msgID")) == (0x01, 0x07):
            return dataclasses.replace(config, nav_pvt_rate=int(values.get("rateUART1", 0))
                                       ), True
        return config, True
    if identity == "CFG-NAV5":
        if values.get("dyn"):
            return dataclasses.replace(config, dyn_model=int(values.get("dynModel", 0))), True
        return config, True
    if identity.startswith("CFG-"):
        return config, False  # a configuration the model does not know
    return config, None
