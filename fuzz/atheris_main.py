"""One atheris (libFuzzer) run of one target: ``python -m fuzz.atheris_main TARGET [libFuzzer
arguments and corpus folders]``. Started by :mod:`fuzz.run`; the project's packages and
pynmea2 are instrumented for coverage (those a target exercises: ``INSTRUMENTED``). The
target's soaks get every input and are checked every ``CHUTEWIND_SOAK_EVERY`` inputs
(default 1000)."""

from __future__ import annotations

import os
import sys

import atheris

#: The packages instrumented for coverage, by default.
ALL_PACKAGES = ("protocol", "ground", "physics", "firmware_sim", "pynmea2", "fuzz")
#: Targets whose code under test lies in fewer packages: only those are instrumented (the
#: rest is imported as it is). Instrumenting all of them costs 8 s at each start (measured,
#: atheris 3, on a 2-CPU host); the protocol decoders alone, half of that.
INSTRUMENTED: dict[str, tuple[str, ...]] = {
    "nmea_framer": ("protocol", "fuzz"),
    "nmea": ("protocol", "pynmea2", "fuzz"),
    "ubx": ("protocol", "pynmea2", "fuzz"),
    "mavlink": ("protocol", "fuzz"),
}


def main() -> None:
    if len(sys.argv) < 2:
        sys.exit("usage: python -m fuzz.atheris_main TARGET [libFuzzer args]")
    name = sys.argv.pop(1)
    with atheris.instrument_imports(include=list(INSTRUMENTED.get(name, ALL_PACKAGES))):
        from fuzz.targets import SOAKS, TARGETS
    target = TARGETS[name]
    soaks = [SOAKS[s]() for s in target.soaks]
    every = int(os.environ.get("CHUTEWIND_SOAK_EVERY", "1000"))

    def one(data: bytes) -> None:
        target.fn(data)
        for soak in soaks:
            soak(data)
            if soak.inputs % every == 0:
                soak.check()

    atheris.Setup(sys.argv, one)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
