"""The network options' mistakes: one line ``chutewind X: error: ...``, exit 2, nothing
written (the error contract of tools/cli.py)."""

from __future__ import annotations

import pytest

from tools.cli import main


@pytest.mark.parametrize(("argv", "match"), [
    (["ground", "--source", "x.nmea", "--station", "hill"], "--station and --sonde-id"),
    (["ground", "--source", "x.nmea", "--publish", "http://h"], "--publish"),
    (["ground", "--source", "x.nmea", "--publish", "mqtt://h/a/+/fix"], "topic prefix"),
    (["ground", "--source", "x.nmea", "--publish", "mqtt://u:pw@h"], "no password in the URL"),
    (["ground", "--source", "x.nmea", "--publish", "mqtt://h", "--station", "hub"],
     "reserved for the hubs"),
    (["ground", "--source", "x.nmea", "--publish", "mqtt://h", "--station", "a/b"],
     "station name"),
    (["ground", "--source", "x.nmea", "--publish", "mqtt://h", "--sonde-id", "a b"],
     "sonde name"),
    (["ground", "--source", "x.nmea", "--publish", "mqtt://h", "--mqtt-ca", "nope.crt"],
     "no such file"),
    (["ground", "--source", "x.nmea", "--publish", "mqtt://h", "--mqtt-password-env",
      "CHUTEWIND_TEST_UNSET_VAR"], "is not set"),
    (["ground", "--source", "mqtt://h:0/x/+/fix"], "port must be 1-65535"),
    (["hub", "--broker", "mqtt://h/a/#"], "topic prefix"),
    (["hub", "--broker", "mqtt://h", "--name", "no spaces"], "hub name"),
    (["hub", "--broker", "mqtt://h", "--bin-m", "0"], "--bin-m"),
    (["fly", "--stations", "9"], "--stations must be 0-8"),
    (["fly", "--stations", "-1"], "--stations must be 0-8"),
    # a products folder that cannot be made: before the hub says or starts anything
    (["hub", "--broker", "mqtt://127.0.0.1:1", "--flight-dir", "/dev/null/hub"],
     "cannot create folder /dev/null/hub"),
    (["fly", "--stations", "2", "--link", "pty"], "over UDP"),
])
def test_network_option_mistakes_are_one_line_exit_2(argv, match, capsys, tmp_path,
                                                     monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and match in err and err.startswith("chutewind "), err
    assert list(tmp_path.iterdir()) == []
