"""The benchmark scripts run and print what they promise: a small case of each that is cheap
enough for the suite (the full runs are in the closing notes and docs). A benchmark that no
longer runs measures nothing: ``bench_ubx.py`` stopped for a while on a changed helper
(``bench_winds.score``) and nothing noticed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.timeout(120)
def test_bench_ubx_runs_and_the_doppler_descent_rate_is_the_better(tmp_path: Path) -> None:
    out = tmp_path / "ubx.json"
    proc = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "bench_ubx.py"), "--seeds", "1",
         "--rates", "1", "--scenarios", "shear", "--json", str(out)],
        cwd=REPO, capture_output=True, text=True, timeout=110)
    assert proc.returncode == 0, proc.stderr
    assert "medians over seeds" in proc.stdout
    (case,) = json.loads(out.read_text())["cases"]
    m = case["median"]
    # UBX carries the receiver's Doppler vertical velocity (velD), NMEA none: the descent rate
    # from altitude differences with 3 m of slow error is several times worse (docs/ubx.md:
    # 0.72 -> 0.08 m/s); both winds within the 0.15 m/s of the truth
    assert m["ubx_descent"] * 5.0 < m["nmea_descent"]
    assert m["nmea_smoothed"] <= 0.15 and m["ubx_smoothed"] <= 0.15
    assert case["runs"][0]["nmea"]["smoothed"]["bins"] >= 50
