"""The docs' parameter tables, generated from the nodes' tables.

``python -m lf_sim.param_docs docs/ROS_STACK.md docs/CONTROLLER.md docs/BAGS.md`` rewrites
every block between ``<!-- params:KEY -->`` and ``<!-- /params -->``;
``tests/test_param_docs.py`` fails when a block and its table disagree.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Sequence

from lf_nav.config import CONTROLLER_PARAMETERS
from lf_nav.param_table import core_markdown_table, markdown_table, update_docs
from lf_sim.config import (MOCAP_PARAMETERS, RECORDER_PARAMETERS, SENSOR_PARAMETERS,
                           SIMULATOR_PARAMETERS)

__all__ = ["doc_tables", "main"]


def doc_tables() -> dict[str, str]:
    """Every generated table by its key."""
    return {"core": core_markdown_table(), "controller": markdown_table(CONTROLLER_PARAMETERS),
            "simulator": markdown_table(SIMULATOR_PARAMETERS),
            "mocap": markdown_table(MOCAP_PARAMETERS),
            "sensor": markdown_table(SENSOR_PARAMETERS),
            "recorder": markdown_table(RECORDER_PARAMETERS)}


def main(argv: Sequence[str] | None = None) -> int:
    """Rewrite the marked tables of the given docs."""
    tables = doc_tables()
    for path in (sys.argv[1:] if argv is None else argv):
        p = Path(path)
        p.write_text(update_docs(p.read_text(), tables))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
