"""Suite-wide fixtures and policy.

Under ``CI=true`` a skipped test is a failure: CI installs every dependency (tools/install.sh
--test), so a skip there means something the suite needs is missing.

The suite runs on two workers (pytest-xdist, ``-n 2 --dist loadgroup``). Tests that pace
themselves on the wall clock (processes talking over ptys, sockets and a broker at a set speed)
all go to one worker, in the ``paced`` group, so they never compete with each other for the
CPU; every other module is a group of its own (its module-scoped fixtures made once).
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
#: Real captures and descents, with their sources and licences (tests/data/SOURCES.md).
TEST_DATA = Path(__file__).resolve().parent / "data"

os.environ.setdefault("RERUN_ANALYTICS", "0")  # no usage analytics from tests (docs/dependencies.md)

# A suite started without job control (``cmd &`` in a script, some runners) inherits SIGINT
# ignored, and so would every process it starts: the tests that press Ctrl-C on a child would
# fail for the way they were launched. Python's own handler here makes the children start
# with the default action (an exec resets handlers, not an ignored signal).
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


#: Test modules whose tests run processes or links paced on the wall clock (the ``paced`` group).
PACED_MODULES = frozenset({
    "firmware/test_loopback.py", "ground/test_linkreader.py",
    "net/test_broker.py", "net/test_fly_network.py", "net/test_hubs.py", "net/test_cli.py",
    "protocol/test_links_pty.py", "protocol/test_links_serial.py", "protocol/test_links_tcp.py",
    "protocol/test_links_udp.py", "protocol/test_mavlink_gcs.py", "protocol/test_gpsd_interop.py",
    "reliability/test_sigkill.py", "reliability/test_sources_die.py",
    "tools/test_fly.py", "tools/test_ground_cli.py", "tools/test_review_cli.py",
    "tools/test_sonde_cli.py",
})


def pytest_collection_modifyitems(config, items) -> None:  # noqa: ANN001 - pytest hook
    tests_dir = Path(__file__).resolve().parent
    missing = sorted(m for m in PACED_MODULES if not (tests_dir / m).is_file())
    if missing:
        raise pytest.UsageError(f"tests/conftest.py: PACED_MODULES names no such file: {missing}")
    for item in items:
        rel = Path(item.fspath).resolve().relative_to(tests_dir).as_posix()
        # the other modules each stay on one worker: their module-scoped fixtures (a whole
        # study, three dropsondes read) are computed once, not once per worker
        item.add_marker(pytest.mark.xdist_group("paced" if rel in PACED_MODULES else rel))


def _in_ci() -> bool:
    return os.environ.get("CI", "").lower() in {"1", "true", "yes"}


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):  # noqa: ANN001 - pytest hook signature
    outcome = yield
    report = outcome.get_result()
    if _in_ci() and report.skipped and not hasattr(report, "wasxfail"):
        report.outcome = "failed"
        report.longrepr = f"skipped under CI=true (not allowed): {report.longrepr}"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """``tests/data``: real receiver captures, dropsondes, soundings (see its SOURCES.md)."""
    return TEST_DATA
