"""``chutewind convert``: every real drop format we read, as the GGA+RMC NMEA a plain GPS sonde
sends. The bytes are the library's (:func:`ground.sources.gps_nmea.gps_epochs`, itself checked
against pynmea2 in tests/ground/test_gps_nmea.py); here: the format is recognised from the
content, each sentence is what pynmea2 reads back (``check=True``), the file flies through
``chutewind ground``, and mistakes are one line, exit 2, with no output file touched."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pynmea2
import pytest

from ground.sources.avaps import read_dfile
from ground.sources.gps_nmea import gps_epochs, nmea_lines
from tools.cli import main

RSS903 = "dropsonde_rss903_2008/D20080815_172011_P.1.gz"
FILES = {  # file under tests/data -> the kind convert must recognise
    RSS903: "dfile",
    "dropsonde_rss903_2008/D20080815_172011_PQC.eol.gz": "eol",
    "dropsonde_qc_eurec4a/D20200122_152800QC.nc": "aspen_nc",
    "dropsonde/D20240811_173334QC.csv": "aspen_csv",
}


@pytest.mark.parametrize("name", sorted(FILES))
def test_each_format_becomes_plain_gga_rmc(name, data_dir, tmp_path, capsys):
    out = tmp_path / "drop.nmea"
    assert main(["convert", str(data_dir / name), "--out", str(out), "--rate-hz", "1"]) == 0
    assert f"({FILES[name]})" in capsys.readouterr().err
    lines = out.read_text("ascii").splitlines()
    kinds = [pynmea2.parse(x, check=True).sentence_type for x in lines]
    assert set(kinds) == {"GGA", "RMC"} and kinds[0::2] == ["GGA"] * (len(kinds) // 2)
    times = [pynmea2.parse(x).timestamp for x in lines[0::2]]
    gaps = {(b.hour * 3600 + b.minute * 60 + b.second) - (a.hour * 3600 + a.minute * 60
                                                         + a.second)
            for a, b in zip(times[:-1], times[1:], strict=True)}
    assert min(gaps) >= 1  # 1 Hz: never two epochs within a second


def test_the_bytes_are_the_librarys_conversion(data_dir, tmp_path):
    out = tmp_path / "drop.nmea"
    assert main(["convert", str(data_dir / RSS903), "--out", str(out)]) == 0
    snd = read_dfile(data_dir / RSS903)
    own = [e for e in snd.epochs if snd.sonde_id is None or e.source == snd.sonde_id]
    want = b"".join(b"".join(nmea_lines(e)) for e in gps_epochs(own, 2.0, velocity="record"))
    assert out.read_bytes() == want


def test_the_converted_drop_flies_through_the_station(data_dir, tmp_path):
    nmea = tmp_path / "drop.nmea"
    assert main(["convert", str(data_dir / RSS903), "--out", str(nmea), "--rate-hz", "1"]) == 0
    fd = tmp_path / "flight"
    assert main(["ground", "--source", str(nmea), "--ground-msl", "0", "--no-predict",
                 "--quiet", "--flight-dir", str(fd)]) == 0
    s = json.loads((fd / "summary.json").read_text())["sondes"][0]
    assert s["release"] is not None and s["wind"]["profile_bins"] > 50


@pytest.mark.parametrize(("source", "argv", "message"), [
    (RSS903, ["--rate-hz", "0"], "--rate-hz"),
    (RSS903, ["--talker", "g1"], "--talker"),
    ("dropsonde/D20240811_173334QC.csv", ["--velocity", "record"], "records no GPS velocity"),
    ("SOURCES.md", [], "none of the drop formats"),
    ("no_such_file.4", [], "no such file"),
    ("dropsonde", [], "is a folder, not a recorded drop"),  # was "no such file"
])
def test_mistakes_are_one_line_and_touch_no_output(source, argv, message, data_dir, tmp_path,
                                                   capsys):
    out = tmp_path / "out.nmea"
    out.write_bytes(b"kept")
    rc = main(["convert", str(data_dir / source), "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and len(err.strip().splitlines()) == 1
    assert out.read_bytes() == b"kept"


def test_out_in_a_missing_folder_is_named_as_given(data_dir, tmp_path, capsys):
    """``--out`` in a folder that does not exist: one line naming the path the user gave
    (not the temporary ``.part`` file the conversion is written through), before any reading."""
    out = tmp_path / "no_such_folder" / "out.nmea"
    rc = main(["convert", str(data_dir / RSS903), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert f"--out {out}: no such folder" in err and ".part" not in err, err
    assert not out.parent.exists()


def test_damaged_d_file_lines_are_counted_and_said(data_dir, tmp_path, capsys):
    # the lines a damaged D-file loses were dropped without a word
    lines = (data_dir / "dropsonde" / "D20240811_174332.7").read_bytes().splitlines(True)
    data = [i for i, ln in enumerate(lines) if ln.startswith(b"AVAPS-D")]
    for i in data[100:103]:
        lines[i] = lines[i][:60] + b"\n"                       # cut: bad_field_count
    lines[data[200]] = lines[data[200]].replace(b"240811", b"24O811", 1)  # bad_time
    src = tmp_path / "D_damaged.7"
    src.write_bytes(b"".join(lines))
    assert main(["convert", str(src), "--out", str(tmp_path / "x.nmea")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == ("chutewind convert: warning: D_damaged.7: 4 damaged lines skipped "
                       "(bad_field_count 3, bad_time 1)"), err
    assert main(["convert", str(data_dir / RSS903), "--out", str(tmp_path / "y.nmea")]) == 0
    assert len(capsys.readouterr().err.strip().splitlines()) == 1  # a sound file: no warning


def test_a_rate_above_the_records_is_said(data_dir, tmp_path, capsys):
    # "--rate-hz 10" on a 2 Hz drop printed "at 10 Hz" and wrote the 2 Hz fixes: no word
    src = str(data_dir / "dropsonde" / "D20240811_174332.7")
    assert main(["convert", src, "--out", str(tmp_path / "a.nmea"), "--rate-hz", "10"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == ("chutewind convert: warning: D20240811_174332.7 holds a fix every 0.5 s "
                       "(median): --rate-hz 10 keeps them all and adds none"), err
    assert main(["convert", src, "--out", str(tmp_path / "b.nmea")]) == 0
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert (tmp_path / "a.nmea").read_bytes() == (tmp_path / "b.nmea").read_bytes()


def test_out_may_be_neither_the_input_nor_a_device(data_dir: Path, tmp_path: Path,
                                                   capsys) -> None:
    # one line, exit 2, nothing touched: the NMEA is renamed over --out, which over the
    # source would lose it and over a device (as root) would replace the device (a FIFO
    # here: a test must not risk a real one)
    src = tmp_path / "drop.gz"
    src.write_bytes((data_dir / "dropsonde_rss903_2008" / "D20080815_172011_P.1.gz")
                    .read_bytes())
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    for out, said in ((src, "would overwrite FILE"), (fifo, "is not a regular file")):
        assert main(["convert", str(src), "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and said in err[0], err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert src.read_bytes()[:2] == b"\x1f\x8b"                    # still the gzipped drop
    # the rate said is the one written: this record has a fix every 0.5 s (2 Hz)
    out = tmp_path / "drop.nmea"
    assert main(["convert", str(src), "--out", str(out), "--rate-hz", "5"]) == 0
    err = capsys.readouterr().err
    assert "epochs at 2 Hz" in err and "--rate-hz 5 keeps them all" in err, err
