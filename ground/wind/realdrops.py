"""Real descents through the whole ground station, scored against ASPEN (tests, benchmarks).

Every real drop of ``tests/data`` (tests/data/SOURCES.md) is a :class:`DropCase`: the raw
record (an AVAPS D-file) or a GPS track (an ASPEN QC file's positions), the reference profile
(ASPEN's QC winds: CSV, EOL or netCDF) and the sonde's parachute. :func:`run_drop` feeds it to
a :class:`ground.station.Station` through one *path*:

- ``dfile``: the D-file's lines as the CLI reads the file (one chunk per line at its time);
- ``nmea2`` / ``nmea1``: what a plain GPS sonde would send, GGA + RMC at 2 or 1 Hz
  (:mod:`ground.sources.gps_nmea`): from a D-file's position lines with their GPS velocity,
  or from a position track with the velocity derived from it.

and scores the station's product (the smoothed profile) against the reference over the 50 m
bins from ``above_surface_m`` up to ``below_top_m`` under the reference's highest GPS
altitude: the RMS vector difference, and how often the difference lies within 2 combined
sigmas (ours and ASPEN's), beside the GPS velocity taken as the wind.

**ASPEN's uncertainty** (:func:`aspen_sigma_ms`), per component and bin: ASPEN keeps only the
4 Hz GPS winds whose own error estimate is at most ``WindErrorLow`` below 10 km and
``WindErrorHigh`` above (NCAR ASPEN documentation, "Wind error check"; 0.6 and 1.6 m/s, the
values its QC files record), so a bin holding ``n`` of its rows is known to at most that
threshold over ``sqrt(n)`` - 0.15 m/s for a well-sampled bin below 10 km, 1.6 m/s for a
bin where ASPEN kept a single row high up. (An upper bound: ASPEN's 10 s smoothing also
draws on the neighbouring rows.)

**A reference without its dynamic correction**: where ASPEN published a profile with no fall
rate (its ``dz`` column empty over the descent: the PTU failed QC, as D20240811_173838) it
could not apply its own correction; the reference is then its winds with that documented
correction re-applied (:func:`ground.wind.evaluate.aspen_dynamic_correction`, the fall rate
from its GPS altitudes), and :attr:`DropResult.reference` says so.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ground.sonde import SondeParams
from ground.sources.avaps import AspenProfile, read_aspen_qc_csv, read_dfile, sonde_from_aspen
from ground.wind.evaluate import aspen_dynamic_correction, aspen_reference_bins
from ground.wind.filter import FilterConfig
from ground.wind.profile import ProfileRow
from protocol.links.base import Chunk

PATHS = ("dfile", "nmea2", "nmea1")
#: ASPEN's wind-error acceptance thresholds (m/s) below and above ``WIND_ERROR_ALT_M``, where
#: its QC file does not record them (NCAR ASPEN documentation, "Wind error check"; the
#: values the EUREC4A ASPEN 3.4 files record).
WIND_ERROR_LOW_MS = 0.6
WIND_ERROR_HIGH_MS = 1.6
WIND_ERROR_ALT_M = 10000.0
#: The parachute ASPEN records for the RD41 in its QC files (900 cm^2, CD 0.61, 320 g): the
#: EOL files of the RSS903 drops record none, and the drag scale calibrates the rest.
RD41_CHUTE = {"ChuteArea": "900", "DragCoef": "0.61", "DropSondeMass": "320"}


@dataclass(frozen=True, kw_only=True)
class DropCase:
    """One real drop: its record, its reference, its sonde."""

    name: str
    family: str
    dfile: Path | None
    reference: AspenProfile | None
    sonde: SondeParams
    ground_msl_m: float = 0.0

    def paths(self) -> tuple[str, ...]:
        """The station paths this drop can be flown through."""
        return PATHS if self.dfile is not None else PATHS[1:]


def drop_cases(data_dir: Path, names: Sequence[str] | None = None) -> list[DropCase]:
    """Every real drop of ``tests/data`` (``data_dir``), in a fixed order; with ``names``
    only those (by :attr:`DropCase.name`: the raw file's or the netCDF file's name), the
    others' files left unread."""
    from ground.sources.aspen_nc import read_aspen_netcdf
    from ground.sources.eol import read_eol

    def wanted(name: str) -> bool:
        return names is None or name in names

    out = []
    # the D-files beside their ASPEN QC CSV: (folder, compressed suffix)
    for folder, gz in (("dropsonde", ""), ("dropsonde_pydropsonde", ".gz")):
        for d in sorted((data_dir / folder).glob(f"D*QC.csv{gz}")):
            stem = d.name[:-len(f"QC.csv{gz}")]
            (raw,) = (data_dir / folder).glob(f"{stem}.[0-9]{gz}")
            if not wanted(raw.name):
                continue
            ref = read_aspen_qc_csv(d)
            family = "RD41 2020 (P-3, HALO)" if stem.startswith("D2020") else "HALO RD41 2024"
            out.append(DropCase(name=raw.name, family=family, dfile=raw, reference=ref,
                                sonde=sonde_from_aspen(ref.params, name=f"RD41 {stem}")))
    for d in sorted((data_dir / "dropsonde_rss903_2008").glob("D*_PQC.eol.gz")):
        stem = d.name[:-len("QC.eol.gz")]
        (raw,) = (data_dir / "dropsonde_rss903_2008").glob(f"{stem}.[0-9].gz")
        if wanted(raw.name):
            out.append(DropCase(name=raw.name, family="RSS903 2008", dfile=raw,
                                reference=read_eol(d),
                                sonde=sonde_from_aspen(RD41_CHUTE, name=f"RSS903 {stem}")))
    for raw in sorted((data_dir / "dropsonde_eurec4a").glob("D*.[0-9]")):
        if wanted(raw.name):
            out.append(DropCase(name=raw.name, family="EUREC4A raw 2020", dfile=raw,
                                reference=None,
                                sonde=sonde_from_aspen(RD41_CHUTE, name=f"RD41 {raw.stem}")))
    for d in sorted((data_dir / "dropsonde_qc_eurec4a").glob("D*QC.nc")):
        if not wanted(d.name):
            continue
        ref = read_aspen_netcdf(d)
        out.append(DropCase(name=d.name, family="EUREC4A QC 2020", dfile=None, reference=ref,
                            sonde=sonde_from_aspen(ref.params, name=f"RD41 {d.stem}")))
    return out


def drop_chunks(case: DropCase, path: str) -> list[Chunk]:
    """The station's input for one path (module docstring)."""
    from ground.sources.files import avaps_items
    from ground.sources.gps_nmea import gps_epochs, nmea_chunks

    if path == "dfile":
        if case.dfile is None:
            raise ValueError(f"{case.name} has no D-file")
        out = []
        last = 0.0
        for t, data, peer in avaps_items(case.dfile):
            last = t if t is not None else last
            out.append(Chunk(data, last, peer))
        return out
    rate = {"nmea2": 2.0, "nmea1": 1.0}[path]
    if case.dfile is not None:
        # everything the drop's own sonde sent, from power-on in the aircraft (P lines) to
        # the sea (S lines): a plain GPS sonde prints its fixes all along
        snd = read_dfile(case.dfile)
        own = [e for e in snd.epochs if snd.sonde_id is None or e.source == snd.sonde_id]
        return nmea_chunks(gps_epochs(own, rate, velocity="record"))
    assert case.reference is not None
    return nmea_chunks(gps_epochs(case.reference.track_epochs(), rate, velocity="track"))


@dataclass(kw_only=True)
class DropResult:
    """One drop through one path: what the station made of it and how it scores."""

    name: str
    family: str
    path: str
    reference: str
    released_by: str | None
    landed_by: str | None
    partial: bool
    bins: int
    rms_ms: float
    gps_velocity_rms_ms: float
    within_2sigma: float
    max_err_over_sigma: float
    cd_horizontal: float | None
    cd_horizontal_sigma: float | None
    rows: list[ProfileRow] = field(default_factory=list)
    worst: list[tuple[float, float, float, float]] = field(default_factory=list)


def without_dynamic_correction(ref: AspenProfile) -> bool:
    """Whether ASPEN published this profile without its dynamic correction: no fall rate
    (``dz``) at any of its wind rows (module docstring)."""
    t, _, _, _ = ref.wind_samples()
    if not len(t):
        return False
    dz = ref.dz_ms[(ref.time_s >= t.min()) & (ref.time_s <= t.max())]
    return bool(np.isnan(dz).all())


def reference_bins(ref: AspenProfile, bin_m: float
                   ) -> tuple[dict[int, tuple[float, float, int]], str]:
    """ASPEN's winds binned like our profile, {bin: (east, north, rows)}, and what they are:
    ``"aspen"``, or ``"aspen+dyncor"`` for a profile published without its dynamic
    correction, re-applied here (module docstring)."""
    t, alt, u, v = ref.wind_samples()
    if not without_dynamic_correction(ref):
        return aspen_reference_bins(t, alt, u, v, bin_m), "aspen"
    ok = np.isfinite(ref.gpsalt_m)
    ta, za = ref.time_s[ok], ref.gpsalt_m[ok]
    dz = (np.interp(t + 1.0, ta, za) - np.interp(t - 1.0, ta, za)) / 2.0
    ua, va = aspen_dynamic_correction(t, u, dz), aspen_dynamic_correction(t, v, dz)
    good = np.isfinite(ua) & np.isfinite(va)
    return aspen_reference_bins(t[good], alt[good], ua[good], va[good], bin_m), "aspen+dyncor"


def aspen_sigma_ms(alt_msl_m: float, rows: int, params: dict[str, str] | None = None
                   ) -> float:
    """ASPEN's 1-sigma per component in a bin of ``rows`` of its rows (module docstring):
    its wind-error threshold at that altitude over sqrt(rows)."""
    params = params or {}
    try:
        low = float(params.get("WindErrorLow", WIND_ERROR_LOW_MS))
        high = float(params.get("WindErrorHigh", WIND_ERROR_HIGH_MS))
    except ValueError:
        low, high = WIND_ERROR_LOW_MS, WIND_ERROR_HIGH_MS
    thr = low if alt_msl_m < WIND_ERROR_ALT_M else high
    return thr / math.sqrt(max(rows, 1))


def score_rows(rows: Sequence[ProfileRow], ref: dict[int, tuple[float, ...]],
               ref_sigma: dict[int, float] | float, bin_m: float
               ) -> tuple[int, float, float, float, list[tuple[float, float, float, float]]]:
    """(bins, RMS vector difference, share within 2 combined sigma, max |diff|/sigma, the
    worst bins as (altitude, |diff|, our sigma, |diff|/sigma)) over the bins of ``ref``
    ({bin: (east, north, ...)}), ``ref_sigma`` the reference's 1-sigma per component (per
    bin, or one figure; 0 for a truth)."""
    errs = []
    for r in rows:
        b = int(math.floor(r.alt_msl_m / bin_m))
        if b not in ref:
            continue
        d = math.hypot(r.wind_e_ms - ref[b][0], r.wind_n_ms - ref[b][1])
        rs = ref_sigma[b] if isinstance(ref_sigma, dict) else ref_sigma
        s = math.hypot(r.sigma_ms, rs)
        errs.append((r.alt_msl_m, d, r.sigma_ms, d / s))
    if not errs:
        return 0, math.nan, math.nan, math.nan, []
    d = np.array([e[1] for e in errs])
    z = np.array([e[3] for e in errs])
    worst = sorted(errs, key=lambda e: -e[3])[:3]
    return (len(errs), float(np.sqrt(np.mean(d * d))), float(np.mean(z <= 2.0)),
            float(z.max()), worst)


def run_drop(case: DropCase, path: str, *, bin_m: float = 50.0, above_surface_m: float = 100.0,
             below_top_m: float = 300.0, sonde: SondeParams | None = None,
             filter_config: FilterConfig | None = None) -> DropResult:
    """Fly one drop through one path of the station and score it (module docstring)."""
    from ground.station import Station

    st = Station(sonde or case.sonde, ground_msl_m=case.ground_msl_m, bin_m=bin_m,
                 filter_config=filter_config)
    fixes: list[tuple[float, float, float, float]] = []

    def on_fix(u) -> None:  # noqa: ANN001 - ground.station.Update
        e = u.epoch
        if u.kind == "fix" and e is not None and e.alt_msl_m is not None \
                and e.vel_e_ms is not None and u.t_s is not None:
            fixes.append((u.t_s, e.alt_msl_m, e.vel_e_ms, e.vel_n_ms))

    st.subscribe(on_fix)
    for c in drop_chunks(case, path):
        st.feed(c)
    st.finish()
    sid = _drop_sonde(st, case)
    s = st.sondes[sid] if sid is not None else None
    rows = st.profile(sid) if sid is not None else []
    rel = s.track.release if s is not None else None
    land = s.track.landing if s is not None else None
    est = s.drag if s is not None else None
    res = DropResult(name=case.name, family=case.family, path=path, reference="",
                     released_by=rel.detected_by if rel is not None else None,
                     landed_by=land.detected_by if land is not None else None,
                     partial=bool(s is not None and s.descent and s.descent["partial"]),
                     bins=0, rms_ms=math.nan,
                     gps_velocity_rms_ms=math.nan, within_2sigma=math.nan,
                     max_err_over_sigma=math.nan,
                     cd_horizontal=est.cd_horizontal if est is not None else None,
                     cd_horizontal_sigma=est.cd_horizontal_sigma if est is not None else None,
                     rows=list(rows))
    if case.reference is None:
        return res
    ref3, res.reference = reference_bins(case.reference, bin_m)
    top = float(np.nanmax(case.reference.gpsalt_m))
    lo, hi = case.ground_msl_m + above_surface_m, top - below_top_m
    ref = {b: (x[0], x[1]) for b, x in ref3.items() if lo <= (b + 0.5) * bin_m <= hi}
    sig = {b: aspen_sigma_ms((b + 0.5) * bin_m, ref3[b][2], case.reference.params)
           for b in ref}
    res.bins, res.rms_ms, res.within_2sigma, res.max_err_over_sigma, res.worst = \
        score_rows(rows, ref, sig, bin_m)
    if rel is not None and fixes:
        f = np.array([x for x in fixes if x[0] > rel.t_s
                      and (land is None or x[0] <= land.t_s)])
        if len(f):
            gps = _bin_means(f[:, 1], f[:, 2], f[:, 3], bin_m)
            common = [b for b in ref if b in gps]
            if common:
                res.gps_velocity_rms_ms = float(np.sqrt(np.mean(
                    [(gps[b][0] - ref[b][0]) ** 2 + (gps[b][1] - ref[b][1]) ** 2
                     for b in common])))
    return res


def _bin_means(alt: np.ndarray, east: np.ndarray, north: np.ndarray, bin_m: float
               ) -> dict[int, tuple[float, float]]:
    idx = np.floor(alt / bin_m).astype(int)
    return {int(i): (float(east[idx == i].mean()), float(north[idx == i].mean()))
            for i in np.unique(idx)}


def _drop_sonde(st, case: DropCase) -> str | None:  # noqa: ANN001 - ground.station.Station
    """The sonde of the drop among those the station heard: the D-file's own sonde, else
    the one with the most fixes."""
    if not st.sondes:
        return None
    if case.dfile is not None:
        sid = read_dfile(case.dfile).sonde_id
        if sid in st.sondes:
            return sid
    return max(st.sondes.values(), key=lambda s: s.track.counters["fixes"]).id


__all__ = ["PATHS", "DropCase", "DropResult", "aspen_sigma_ms", "drop_cases", "drop_chunks",
           "reference_bins", "run_drop", "score_rows", "without_dynamic_correction"]
