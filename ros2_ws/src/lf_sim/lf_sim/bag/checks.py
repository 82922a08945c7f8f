"""The bag CLIs' checks of their command line, made before any work (docs/BAGS.md "Refused input").

Pure (no rclpy). A rule is written once, as text (``"> 0"``, ``">= 0"``, ``">= 1"``; a tuple of
them for both bounds: ``(">= 1", "<= 1000000")``), and used both to check a flag and to say the
rule in its ``--help``; every value must also be finite.
`refuse` turns the broken rules into one `lf_nav.errors.InputError` (one line, exit status 2
through `lf_nav.errors.cli_main`).
"""

from __future__ import annotations

import argparse
import math
import operator
import re
from typing import Any, Mapping, Sequence, Tuple, Union

from lf_nav.errors import InputError

__all__ = ["number_errors", "refuse", "with_rule", "topic_name_errors"]

_TOPIC = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]*)+")
_OPS = {">": operator.gt, ">=": operator.ge, "<": operator.lt, "<=": operator.le}


def _holds(value: float, rule: str) -> bool:
    op, _, bound = rule.partition(" ")
    return _OPS[op](value, float(bound))


Rule = Union[str, Tuple[str, ...]]


def _rule_text(rule: Rule) -> str:
    return rule if isinstance(rule, str) else " and ".join(rule)


def number_errors(values: Mapping[str, Any] | argparse.Namespace,
                  rules: Mapping[str, Rule]) -> list[str]:
    """Every broken rule: ``values`` flag -> value (or parsed arguments: ``--flush-period`` is
    ``args.flush_period``), ``rules`` flag -> rule (``"> 0"``, ...).

    A value that is not a finite number breaks every rule (``nan``, ``inf``).
    """
    if isinstance(values, argparse.Namespace):
        values = {flag: getattr(values, flag.lstrip("-").replace("-", "_")) for flag in rules}
    errors = []
    for flag, rule in rules.items():
        value = values[flag]
        if value is None:
            continue
        parts = (rule,) if isinstance(rule, str) else rule
        if not math.isfinite(float(value)) or not all(_holds(float(value), r) for r in parts):
            errors.append(f"{flag} must be a finite number {_rule_text(rule)}, got {value}")
    return errors


def with_rule(text: str, rules: Mapping[str, Rule], flag: str, default: Any) -> str:
    """A flag's help text with its rule and default: ``"speed factor (> 0; default 1)"``."""
    return f"{text} ({_rule_text(rules[flag])}; default {default})"


def topic_name_errors(flag: str, names: Sequence[str]) -> list[str]:
    """Broken rules of absolute topic names given on the command line."""
    return [f"{flag} {name!r} is not an absolute topic name (/a/b_2: each part a letter or _, "
            f"then letters, digits, _)" for name in names if not _TOPIC.fullmatch(name)]


def refuse(errors: Sequence[str]) -> None:
    """Raise one `InputError` listing every broken rule (nothing when there are none)."""
    if errors:
        raise InputError("; ".join(errors))
