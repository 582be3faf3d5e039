"""The repository is ``ruff check`` clean with its own configuration (pyproject.toml's
``[tool.ruff]``): the rule of docs/design.md's conventions, held by the suite so that CI
(``.ci/run``) enforces it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_ruff_check_is_clean() -> None:
    r = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "."], cwd=REPO,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
