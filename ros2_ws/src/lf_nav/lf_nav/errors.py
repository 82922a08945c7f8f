"""Bad input versus bugs: lf's one input-error base and the one top-level handler of its CLIs.

Pure (no rclpy). Every tool raises its own `InputError` subclass for input it refuses
(`lf_sim.model.world.WorldError`, `lf_sim.bag.reader.BagError`, ...; the nodes'
`lf_nav.param_table.NodeConfigError` is a `ValueError` through
`lf_nav.core.params.ParameterError` and is treated the same). `cli_main` runs a tool's body:

- bad input: one line ``<tool>: <message>`` on stderr, exit status 2, no traceback;
- Ctrl-C: exit status 130 (the body cleans up in its own ``finally``);
- anything else is a bug in lf: the traceback, then a line saying so, exit status 70
  (``EX_SOFTWARE``).

Checks that every CLI makes before it does any work are here too (`check_output_dir`,
`check_input_file`), so that "the output folder is a file" reads the same everywhere.
"""

from __future__ import annotations

import os
import sys
import tempfile
import traceback
from pathlib import Path
from typing import Callable

__all__ = ["InputError", "bad_input_types", "EXIT_BAD_INPUT", "EXIT_BUG", "EXIT_INTERRUPTED",
           "cli_main", "check_output_dir", "check_input_file"]

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
EXIT_BUG = 70


class InputError(ValueError):
    """Input lf refuses (a file, an argument, a parameter); the message names it and the rule."""


def bad_input_types() -> tuple[type[BaseException], ...]:
    """The exception types `cli_main` reports as bad input (one line, exit 2).

    Looked up when needed: `lf_nav.core.params` loads the compiled core, which a one-line
    refusal should not wait for."""
    try:
        from lf_nav.core.params import ParameterError
    except ImportError:                       # the core itself is broken: a bug, not input
        return (InputError,)
    return (InputError, ParameterError)


def cli_main(tool: str, body: Callable[[], int | None]) -> int:
    """Run ``body`` and turn its outcome into an exit status (see the module docstring).

    Parameters
    ----------
    tool : str
        The name in front of every message (``analyze``, ``experiment``, ...).
    body : callable
        The tool's work; returns its exit status (None is 0).
    """
    try:
        code = body()
    except KeyboardInterrupt:
        print(f"{tool}: interrupted", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    except Exception as e:                    # noqa: BLE001 - the one place that catches all
        if isinstance(e, InputError) or isinstance(e, bad_input_types()):
            print(f"{tool}: error: {e}", file=sys.stderr, flush=True)
            return EXIT_BAD_INPUT
        traceback.print_exc()
        print(f"{tool}: internal error: this is a bug in lf, not a problem with your input; "
              f"please report it with the traceback above", file=sys.stderr, flush=True)
        return EXIT_BUG
    return int(code or 0)


def check_output_dir(path: str | os.PathLike, what: str = "--out") -> Path:
    """Refuse an output folder that cannot be one, before any work is done.

    The folder may exist (it is written into) or not (it is created later); it must not be a
    file, lie below a file, or sit where this process cannot create or write it. Permission
    bits are not trusted (``os.access`` says yes to root under ``/proc``): the folder is really
    created, with a probe file in it, and whatever this check created is removed again, so a
    refused run, or a check alone, leaves nothing behind.

    Raises
    ------
    InputError
        Naming ``what``, the path and the rule.
    """
    p = Path(path)
    if not str(path).strip():
        raise InputError(f"{what} must not be empty (got {str(path)!r})")
    if p.exists() and not p.is_dir():
        raise InputError(f"{what} {str(p)!r} is a file, not a folder")
    parent = p
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{what} {str(p)!r} lies below {str(parent)!r}, which is a file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{what} {str(p)!r} cannot be created or written: no permission to "
                         f"write in {str(parent)!r}")
    _probe_writable(p, what)
    return p


def _probe_writable(folder: Path, what: str) -> None:
    """Create ``folder`` (with its missing parents) and a probe file in it, then remove all
    that was created; an `InputError` naming ``what`` if the system refuses any of it."""
    created: list[Path] = []
    d = folder
    while not d.exists():
        created.append(d)
        d = d.parent
    try:
        for d in reversed(created):
            os.mkdir(d)
        fd, probe = tempfile.mkstemp(prefix=".lf-write-probe-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        reason = e.strerror or type(e).__name__
        raise InputError(f"{what} {str(folder)!r} cannot be created or written: {reason} "
                         f"(an output folder must be one this process can create and write "
                         f"in)") from None
    finally:
        for d in created:                   # deepest first
            try:
                os.rmdir(d)
            except OSError:
                pass


def check_input_file(path: str | os.PathLike, what: str) -> Path:
    """Refuse an input file that is empty (``""``), does not exist, is a folder or cannot be
    read."""
    if not str(path).strip():
        raise InputError(f"{what} must not be empty (got {str(path)!r})")
    p = Path(path)
    if not p.exists():
        raise InputError(f"{what} {str(p)!r} does not exist")
    if p.is_dir():
        raise InputError(f"{what} {str(p)!r} is a folder, not a file")
    if not os.access(p, os.R_OK):
        raise InputError(f"{what} {str(p)!r} cannot be read (permission denied)")
    return p
