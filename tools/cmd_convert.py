"""``chutewind convert FILE --out F.nmea``: a recorded drop as a plain GPS sonde would send it.

Thin front end over :mod:`ground.sources.gps_nmea`: GGA + RMC NMEA at ``--rate-hz`` (1 or
2 Hz: what a plain GPS sonde gives a ground station), from any recorded track we read:

- an AVAPS D-file (``D*.N``, plain or gzipped): the drop's own sonde's fixes from power-on
  to the surface, with the record's GPS velocity (``--velocity record``);
- an ASPEN QC netCDF (``*QC.nc``), an ASPEN QC CSV export or an NCAR EOL file (``*.eol``,
  plain or gzipped): the QC'd GPS track, its velocity derived from the track
  (``--velocity track``: they carry no GPS velocity).

The output reads back with ``chutewind ground --source F.nmea`` (each epoch's own time of day).
See docs/cli.md ("convert") and docs/winds.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

#: What ``--velocity`` may say; ``auto``: the record's where it has one, else the track's.
VELOCITY_CHOICES = ("auto", "record", "track")
#: The input kinds, as :func:`input_kind` names them.
INPUT_KINDS = ("dfile", "aspen_nc", "aspen_csv", "eol")
#: How much of a file (after gunzipping) tells its kind.
HEAD_BYTES = 65536


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "convert", help="a recorded drop (AVAPS D-file, ASPEN QC netCDF/CSV, EOL) as the "
                        "GGA+RMC NMEA a plain GPS sonde would send",
        description="Turn a recorded drop into the NMEA a plain GPS sonde would print: GGA "
                    "(position, altitude MSL) and RMC (speed over ground, course) once per "
                    "epoch, nothing else. Fly it through the station with chutewind ground "
                    "--source OUT.")
    p.add_argument("source", metavar="FILE",
                   help="an AVAPS D-file, an ASPEN QC netCDF or CSV, or an EOL file")
    p.add_argument("--out", metavar="F.nmea", required=True,
                   help="the NMEA file to write ('-': standard output)")
    p.add_argument("--rate-hz", metavar="HZ", type=float, default=2.0,
                   help="the receiver's output rate (default 2): the record's fixes thinned "
                        "to it, never interpolated")
    p.add_argument("--velocity", choices=VELOCITY_CHOICES, default="auto",
                   help="speed and course from the record's GPS velocity or derived from the "
                        "track (default auto: the record's where the format has one)")
    p.add_argument("--talker", default="GP", help="NMEA talker id (default GP)")
    return p


def input_kind(path: Path) -> str:
    """One of :data:`INPUT_KINDS` for an existing file, from its content (GroundError for
    a file of none of them)."""
    import zlib

    from ground.errors import GroundError
    from ground.sources.avaps import looks_like_dfile
    from ground.sources.files import open_maybe_gzip

    try:
        with open_maybe_gzip(path) as f:
            head = f.read(HEAD_BYTES)
    except (OSError, EOFError, zlib.error) as exc:
        raise GroundError(f"cannot read {path}: {exc}", data=str(path)) from exc
    if head.startswith((b"CDF\x01", b"CDF\x02", b"\x89HDF")):
        return "aspen_nc"
    if looks_like_dfile(head):
        return "dfile"
    text = head.decode("latin-1")
    if "Data Type/Direction" in text:
        return "eol"
    if text.startswith("# ASPEN") or "gpsalt[meters]" in text:
        return "aspen_csv"
    raise GroundError(f"{path} is none of the drop formats convert reads (AVAPS D-file, ASPEN "
                      "QC netCDF or CSV, EOL)", data=str(path))


def read_track(path: Path, kind: str, velocity: str,
               damaged: dict[str, int] | None = None):  # noqa: ANN201 - list[Epoch], str
    """The recorded epochs of ``path`` and the velocity source to use with them; the lines
    of a D-file that could not be used are counted into ``damaged`` by reason."""
    from ground.errors import GroundError
    from ground.sources.aspen_nc import read_aspen_netcdf
    from ground.sources.avaps import DAMAGED_LINE_REASONS, read_aspen_qc_csv, read_dfile
    from ground.sources.eol import read_eol

    if kind == "dfile":
        snd = read_dfile(path)
        if damaged is not None:
            damaged.update({k: snd.counters[k] for k in DAMAGED_LINE_REASONS
                            if snd.counters.get(k)})
        epochs = [e for e in snd.epochs if snd.sonde_id is None or e.source == snd.sonde_id]
        return epochs, "record" if velocity == "auto" else velocity
    reader = {"aspen_nc": read_aspen_netcdf, "aspen_csv": read_aspen_qc_csv,
              "eol": read_eol}[kind]
    if velocity == "record":
        raise GroundError(f"{path.name} ({kind}) records no GPS velocity: use --velocity track "
                          "or auto", data=str(path))
    return reader(path).track_epochs(), "track"


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ground.products import atomic_write_bytes
    from ground.sources.gps_nmea import gps_epochs, nmea_lines
    from tools.errors import UsageError, check_outputs, check_writable

    src = Path(args.source)
    if src.is_dir():
        raise UsageError(f"{src} is a folder, not a recorded drop")
    if not src.is_file():
        raise UsageError(f"no such file: {src}")
    if not (args.rate_hz > 0 and args.rate_hz <= 20):
        raise UsageError(f"--rate-hz must be in (0, 20], got {args.rate_hz:g}")
    if len(args.talker) != 2 or not args.talker.isalpha() or not args.talker.isupper():
        raise UsageError(f"--talker must be two capital letters, got {args.talker!r}")
    out = None if args.out == "-" else Path(args.out)
    check_writable("--out", out)
    check_outputs({"--out": out}, {"FILE": src})
    kind = input_kind(src)
    damaged: dict[str, int] = {}
    epochs, vel = read_track(src, kind, args.velocity, damaged)
    fixes = gps_epochs(epochs, args.rate_hz, velocity=vel)
    if not fixes:
        raise UsageError(f"{src.name}: no 3-D fix with a time to convert")
    data = b"".join(b"".join(nmea_lines(e, args.talker)) for e in fixes)
    if out is None:
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
    else:
        atomic_write_bytes(out, data)
    t0, t1 = fixes[0].time_utc_s, fixes[-1].time_utc_s
    # the fixes are thinned to the rate, never made up: a rate above the record's is said
    step = float(np.median(np.diff([e.time_utc_s for e in fixes]))) if len(fixes) > 1 else 0.0
    rate_hz = min(args.rate_hz, 1.0 / step) if step > 0 else args.rate_hz
    print(f"chutewind convert: {src.name} ({kind}) -> {args.out}: {len(fixes)} epochs at "
          f"{rate_hz:g} Hz over {t1 - t0:.0f} s (GGA+RMC, velocity from the {vel})",
          file=sys.stderr)
    if step * args.rate_hz > 1.5:
        print(f"chutewind convert: warning: {src.name} holds a fix every {step:g} s "
              f"(median): --rate-hz {args.rate_hz:g} keeps them all and adds none",
              file=sys.stderr)
    if damaged:
        print(f"chutewind convert: warning: {src.name}: {sum(damaged.values())} damaged lines "
              "skipped (" + ", ".join(f"{k} {v}" for k, v in damaged.items()) + ")",
              file=sys.stderr)
    return 0
