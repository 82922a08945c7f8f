"""lf_nav.core must import with rclpy and the message packages unavailable (STYLE rule 1)."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "ros2_ws" / "src" / "lf_nav"

SCRIPT = textwrap.dedent("""
    import importlib.abc
    import sys

    BLOCKED = ("rclpy", "lf_msgs", "rosidl_runtime_py", "geometry_msgs", "nav_msgs")

    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ImportError("blocked for the test: " + name)
            return None

    sys.meta_path.insert(0, Block())
    import lf_nav.core as core
    from lf_nav.core import (bounds, controller, deactivation, geometry, graph, leader,
                             observation, params, potentials, sensing)
    leaked = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
    assert not leaked, leaked
    assert "rclpy" not in sys.modules
    res = core.compute_input(core.LocalObservation(), core.PRESETS["simulation"])
    assert (res.u == 0).all()
    print("OK")
""")


def test_core_imports_without_rclpy() -> None:
    env = dict(os.environ, PYTHONPATH=str(SRC))
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                          env=env, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == "OK", (
        f"import of lf_nav.core with rclpy blocked failed:\nstdout={proc.stdout}\n"
        f"stderr={proc.stderr}")


def test_blocker_really_blocks() -> None:
    """The finder must make rclpy unimportable (else the test above proves nothing)."""
    script = SCRIPT.split("import lf_nav.core as core")[0] + textwrap.dedent("""
        try:
            import rclpy  # noqa: F401
        except ImportError:
            print("BLOCKED")
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60)
    assert proc.stdout.strip() == "BLOCKED", proc.stderr
