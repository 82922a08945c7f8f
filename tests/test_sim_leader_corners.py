"""The leader's path tracking at corners (issue 10, 2.): no corner cutting, no deadlock.

A pure-pursuit leader with an unclamped 0.2 m carrot cut the inside corners of the Fig. 6
worlds, came within d_o of the small inside-corner circles (placed eta from the path) and stopped
for good at 2 eta <= 0.25 m. With the carrot clamped at the next vertex (`lf_nav.core.leader`)
a lone leader passes every corner with its clearance exactly eta.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from lf_nav.core.leader import arc_length_of
from lf_nav.core.sensing import segments_obstacle_distance, point_obstacle_distance
from lf_sim.studies import FIG_WIDTHS, STUDIES
from lf_sim.model.batch import simulate
from lf_sim.model.envgen import Fig6Spec, fig6_world
from lf_sim.model.obstacles import make_obstacles
from lf_sim.model.world import world_from_mapping

ROOT = Path(__file__).resolve().parents[1]
WIDTHS = FIG_WIDTHS                                   # 0.21 .. 0.60 m, the studies' grid
TURNS = (30, 60, 90, -30, -60, -90)


def _lone_leader_world(two_eta: float, phi_deg: float, before: float = 0.5,
                       circles: bool = False):
    """A Fig. 6 world with one corner and only the leader, `before` m ahead of the corner."""
    spec = Fig6Spec(eta=two_eta / 2, phis=(math.radians(phi_deg),), ells=(2.0,), ell_s=0.0,
                    ell_0=2.0, ell_f=1.0)
    m = fig6_world(spec, count=1, max_steps=4000)
    path = np.array(m["path"])
    d = (path[1] - path[0]) / np.linalg.norm(path[1] - path[0])
    start = path[1] - before * d
    m["robots"] = [{"name": "robot_1", "x": float(start[0]), "y": float(start[1]), "yaw": 0.3}]
    m["leader"] = "robot_1"
    m["finish"] = {"arc_length": spec.ell_0 + 1.0}
    m["sensing"]["circles"] = circles
    return world_from_mapping(m), spec


@pytest.mark.parametrize("phi", TURNS)
@pytest.mark.parametrize("two_eta", WIDTHS)
def test_lone_leader_passes_every_fig6_corner(two_eta: float, phi: float) -> None:
    world, spec = _lone_leader_world(two_eta, phi)
    r = simulate(world, record=True)
    m = r.metrics
    s_end = arc_length_of(r.positions[-1, 0], world.path) - spec.ell_0
    assert m["outcome"] == "success", (
        f"2eta={two_eta} phi={phi}: {m['outcome']} {s_end:+.3f} m from the corner after "
        f"{m['steps']} steps")
    assert all(v == 0 for v in m["violations"].values()), m["violations"]
    # no corner cutting: the leader keeps the path's own clearance eta to the obstacles
    assert m["min_obstacle_distance"] >= spec.eta - 1e-9, m["min_obstacle_distance"]


@pytest.mark.parametrize("case", [c for st in ("fig8", "fig9") for c in STUDIES[st]],
                         ids=lambda c: f"{c.study}-{c.name}")
@pytest.mark.parametrize("two_eta", (0.21, 0.25, 0.40))
def test_lone_leader_passes_the_study_worlds(case, two_eta: float) -> None:
    """The Figs. 8-9 worlds themselves (one and two corners), the leader alone at its start."""
    spec = Fig6Spec(eta=two_eta / 2, phis=case.phis, ells=case.ells, ell_0=case.ell_0)
    m = fig6_world(spec, count=1, max_steps=int(3 * spec.finish / 0.0066))
    m["robots"] = [{"name": "robot_1", "x": 0.0, "y": 0.0, "yaw": 0.0}]
    m["leader"] = "robot_1"
    r = simulate(world_from_mapping(m), record=False)
    assert r.metrics["outcome"] == "success", (case.name, two_eta, r.metrics)
    assert all(v == 0 for v in r.metrics["violations"].values()), r.metrics["violations"]
    assert r.metrics["min_obstacle_distance"] >= spec.eta - 1e-9


def test_lone_leader_passes_the_sec6_l_corridor() -> None:
    mapping = yaml.safe_load((ROOT / "worlds" / "sec6_l_corridor.yaml").read_text())
    leader = next(r for r in mapping["robots"] if r["name"] == mapping["leader"])
    mapping["robots"] = [leader]
    world = world_from_mapping(mapping, base_dir=str(ROOT / "worlds"))
    r = simulate(world, record=True)
    assert r.metrics["outcome"] == "success", r.metrics
    assert all(v == 0 for v in r.metrics["violations"].values()), r.metrics["violations"]


@st.composite
def clear_paths(draw: st.DrawFn):
    """A random polyline (2-5 turns of 20-150 deg) and circles off its segments' sides."""
    k = draw(st.integers(2, 5))
    heading = draw(st.floats(-math.pi, math.pi))
    pts = [np.zeros(2)]
    for n in range(k):
        if n:
            heading += math.radians(draw(st.floats(20.0, 150.0))) * draw(st.sampled_from([-1,
                                                                                         1]))
        ln = draw(st.floats(0.3, 1.0))
        pts.append(pts[-1] + ln * np.array([math.cos(heading), math.sin(heading)]))
    path = np.array(pts)
    circles = []
    for _ in range(draw(st.integers(2, 8))):
        seg = draw(st.integers(0, k - 1))
        f = draw(st.floats(0.1, 0.9))
        t = path[seg + 1] - path[seg]
        normal = np.array([-t[1], t[0]]) / np.linalg.norm(t) * draw(st.sampled_from([-1, 1]))
        r = draw(st.floats(0.01, 0.3))
        gap = draw(st.floats(0.101, 0.3))
        circles.append([*(path[seg] + f * t + (gap + r) * normal), r])
    return path, np.array(circles)


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(case=clear_paths())
def test_lone_leader_never_deadlocks_on_a_clear_path(case) -> None:
    """Path clear of obstacles by more than d_o, no neighbours: the leader reaches the end."""
    path, circles = case
    clear = segments_obstacle_distance(path[:-1], path[1:],              # exact
                                       make_obstacles(circles, np.zeros((0, 2, 2))))
    assume(clear.min() > 0.1005)   # a circle placed beside one segment may cut another
    total = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    m = {"name": "clear_path", "params": "simulation",
         "robots": [{"name": "L", "x": 0.0, "y": 0.0, "yaw": 0.0}],
         "leader": "L", "path": path.tolist(),
         "obstacles": {"circles": [{"x": float(a), "y": float(b), "r": float(c)}
                                   for a, b, c in circles]},
         "finish": {"arc_length": total - 1e-6}, "max_steps": int(3 * total / 0.0066) + 50,
         "sensing": {"n_rays": 360, "circles": False}}
    world = world_from_mapping(m)
    r = simulate(world, record=True)
    assert r.metrics["outcome"] == "success", (r.metrics, path.tolist(), circles.tolist())
    dist = np.array([point_obstacle_distance(p[None], world.obstacles)[0]
                     for p in r.positions[:, 0]])
    assert dist.min() >= clear.min() - 1e-9, "the leader left its path"
