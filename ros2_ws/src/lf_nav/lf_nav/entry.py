"""Console entry points: import the node's module, then run its ``main``.

A Ctrl-C while the (numpy, numba, rclpy) imports are still running ends the process quietly with
status 130 instead of a KeyboardInterrupt traceback; after the imports the module's own ``main``
handles signals (`lf_nav.ros_toolkit.init_ros`, `lf_nav.errors.cli_main`). lf_sim's entry points
use `run` too.
"""

from __future__ import annotations

import importlib

#: = `lf_nav.errors.EXIT_INTERRUPTED` (not imported: this module must import nothing heavy).
EXIT_INTERRUPTED = 130

__all__ = ["run", "controller"]


def run(module: str) -> int:
    """Import ``module`` and return its ``main()``; 130 if interrupted while importing."""
    try:
        main = importlib.import_module(module).main
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    return main()


def controller() -> int:
    """``ros2 run lf_nav controller``."""
    return run("lf_nav.nodes.controller")
