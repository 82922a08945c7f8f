"""The bad-input corpus's one assertion: a clean refusal that names the field and the rule.

Used by every ``tests/test_bad_input_*.py``: run a command (a CLI in a subprocess, or a callable
in process), then check the exit status, that no traceback reached the user, that the message
names what it should, and that nothing was written.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Case:
    """One bad input.

    Attributes
    ----------
    id : str
        Short name (the pytest id).
    argv : tuple of str
        The command; ``{tmp}`` is replaced by the test's temporary folder.
    names : tuple of str
        Words the error message must contain (the field and the rule), case-insensitive.
    code : int
        The expected exit status (2: bad input).
    not_written : tuple of str
        Paths (with ``{tmp}``) that must not exist afterwards.
    """

    id: str
    argv: tuple[str, ...]
    names: tuple[str, ...]
    code: int = 2
    not_written: tuple[str, ...] = ()


def run_cli(argv: Sequence[str], tmp: Path, timeout: float = 120.0,
            env: dict | None = None) -> subprocess.CompletedProcess:
    """Run ``argv`` (``{tmp}`` substituted) with the repo's Python; capture its output."""
    args = [a.replace("{tmp}", str(tmp)) for a in argv]
    if args and args[0] == "python":
        args[0] = sys.executable
    if args and args[0].startswith("scripts/"):
        args[0] = str(REPO / args[0])
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run(args, cwd=tmp, capture_output=True, text=True, timeout=timeout,
                          env=e, stdin=subprocess.DEVNULL)


def assert_refused(result: subprocess.CompletedProcess, names: Iterable[str], code: int = 2,
                   not_written: Iterable[Path] = ()) -> None:
    """The refusal is clean: status ``code``, no traceback, the message names ``names``,
    and none of ``not_written`` exists."""
    out = result.stdout + result.stderr
    assert result.returncode == code, (f"exit {result.returncode}, expected {code}\n{out}")
    assert "Traceback (most recent call last)" not in out, out
    low = out.lower()
    for word in names:
        assert word.lower() in low, f"message does not name {word!r}:\n{out}"
    for p in not_written:
        assert not Path(p).exists(), f"{p} was written by a refused run\n{out}"
