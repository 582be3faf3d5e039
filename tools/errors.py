"""User-facing error handling shared by every subcommand.

Every package has one small exception family rooted in ``ValueError``; the CLI turns any of
them (and missing or unreadable files) into one line on stderr and exit code 2.
"""

from __future__ import annotations

import os
from collections.abc import Mapping


class UsageError(ValueError):
    """A command-line mistake the user can fix (bad flag combination, unknown name...)."""


def user_error_types() -> tuple[type[BaseException], ...]:
    """The exception types the CLI reports as a user mistake (exit 2, one line).

    Imported lazily so that ``chutewind --help`` does not import numpy, scipy or pymavlink.
    """
    from firmware_sim.errors import FirmwareError
    from ground.errors import GroundError
    from physics.errors import PhysicsError
    from protocol.errors import ProtocolError

    return (
        UsageError,
        PhysicsError,
        ProtocolError,
        FirmwareError,
        GroundError,
        FileNotFoundError,
        IsADirectoryError,
        NotADirectoryError,
        PermissionError,
    )


#: What :func:`check_outputs` takes: a path, or None where the option was not given.
PathMap = Mapping[str, str | os.PathLike[str] | None]


def check_outputs(outputs: PathMap, inputs: PathMap | None = None) -> None:
    """UsageError when an output would overwrite a file the command reads or another of its
    outputs, or is a device or a pipe: ``outputs`` and ``inputs`` map what names a file (an
    option, ``FILE``) to its path, None (or ``-``, standard output) where there is none.
    Checked before any output is made, so that a mistyped path costs nothing."""
    seen: dict[str, str] = {}
    for name, path in (inputs or {}).items():
        if path is not None and str(path) != "-":
            seen.setdefault(os.path.realpath(os.fspath(path)), name)
    for name, path in outputs.items():
        if path is None or str(path) == "-":
            continue
        key = os.path.realpath(os.fspath(path))
        if os.path.exists(key) and not (os.path.isfile(key) or os.path.isdir(key)):
            # products are written to a temporary file and renamed over the path: over a
            # device (as root) that would replace /dev/null or /dev/full with a file
            raise UsageError(f"{name} {path} is not a regular file (a device or a pipe): "
                             "give a file path, or - for standard output")
        if key in seen:
            raise UsageError(f"{name} {path} would overwrite {seen[key]}: give another path")
        seen[key] = name


def check_writable(name: str, path: str | os.PathLike[str] | None) -> None:
    """UsageError unless ``path`` (an option's output file; None: not given) can be created
    where it is: a file, not a folder, in a folder that exists."""
    if path is None or str(path) == "-":
        return
    parent = os.path.dirname(os.path.abspath(os.fspath(path)))
    if os.path.isdir(path):
        raise UsageError(f"{name} {path} is a folder, not a file")
    if not os.path.isdir(parent):
        raise UsageError(f"{name} {path}: no such folder {parent}")
