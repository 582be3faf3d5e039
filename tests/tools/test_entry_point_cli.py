"""The ``chutewind`` entry point itself (tools/cli.py): what every subcommand's mistakes look
like, as README.md and docs/cli.md promise them - one line ``chutewind COMMAND: error: ...``,
exit 2, nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from tools.cli import main


@pytest.mark.parametrize("argv", [
    ["fly", "--bogus"],
    ["ground", "--source", "x.nmea", "--bogus"],
    ["sonde", "--speed", "max", "stray"],
    ["design", "--bogus"],
    ["convert", "x.nmea", "--out", "y.nmea", "--bogus"],
])
def test_unknown_option_names_the_command(argv: list[str], tmp_path: Path, monkeypatch,
                                          capsys) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert err.count("\n") == 1, err
    assert err.startswith(f"chutewind {argv[0]}: error: unrecognized arguments: "), err
    assert list(tmp_path.iterdir()) == []


def test_unknown_option_without_a_command(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--bogus"])
    assert exc.value.code == 2
    assert capsys.readouterr().err == "chutewind: error: unrecognized arguments: --bogus\n"


def test_gps_file_without_timing_one_line(tmp_path: Path, capsys) -> None:
    """``sonde --gps FILE`` plays a capture at its recorded pace: a file that records none
    (here 300 random bytes) is one line that names the file and says why - no hint at an
    option the command does not have - and the downlink file is not made."""
    noise = tmp_path / "noise.bin"
    noise.write_bytes(bytes(range(256)) + bytes(44))
    out = tmp_path / "hil.nmea"
    assert main(["sonde", "--gps", str(noise), "--speed", "max", "--link", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("chutewind sonde: error: "), err
    assert "no recorded timing" in err and "timing=" not in err, err
    assert not out.exists()
