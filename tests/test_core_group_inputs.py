"""`group_inputs` (one compiled call per batch step) equals the per-robot node path.

The ROS stack runs `sensing.observe_from` in the sensor node and `compute_input` in each
controller; the batch simulator runs `controller.group_inputs`. Both must give the same u_i and
N_i^sigma on the same state, bit for bit (they run the same kernels in the same order).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lf_nav.core.controller import compute_input, group_inputs
from lf_nav.core.leader import arc_lengths_of, path_to_body
from lf_nav.core.sensing import Obstacles, observe_from, point_obstacle_distance, sensing_graph
from lf_sim.model.batch import simulate
from lf_sim.model.envgen import Fig6Spec, fig6_world
from lf_sim.model.world import world_from_mapping


def _node_path(world, x, yaws, deactivation=True):
    """What the sensor node + N controller nodes compute, robot by robot."""
    p, ob = world.params, world.obstacles
    e_s = sensing_graph(x, ob, p)
    near = point_obstacle_distance(x, ob) <= p.d_s
    u = np.zeros_like(x)
    keep = np.zeros((len(x), len(x)), dtype=bool)
    for i in range(len(x)):
        idx = np.flatnonzero(e_s[i])
        obs = observe_from(x, yaws, i, idx, ob if near[i] else Obstacles(), p, world.n_rays,
                           circles=world.circles_mode)
        path = path_to_body(world.path, x[i], float(yaws[i])) if i == world.leader else None
        res = compute_input(obs, p, path_body=path, deactivation=deactivation,
                            use_circles=world.circles_mode)
        c, s = math.cos(yaws[i]), math.sin(yaws[i])
        u[i] = [c * res.u[0] - s * res.u[1], s * res.u[0] + c * res.u[1]]
        keep[i, idx[res.sigma]] = True
    return u, keep


@pytest.mark.parametrize("circles", [False, True], ids=["points", "circles"])
@pytest.mark.parametrize("deactivation", [True, False], ids=["deact", "no_deact"])
def test_group_inputs_equals_the_node_path_on_recorded_states(circles: bool,
                                                              deactivation: bool) -> None:
    m = fig6_world(Fig6Spec(eta=0.15, phis=(math.pi / 2,), ells=(1.5,)), count=10, seed=3)
    m["sensing"]["circles"] = circles
    world = world_from_mapping(m)
    run = simulate(world, record=True, max_steps=900, deactivation=deactivation)
    rng = np.random.default_rng(0)
    yaw_sets = [world.yaws, rng.uniform(-np.pi, np.pi, len(world.yaws))]
    checked = 0
    for k in range(0, len(run.positions), 25):
        for yaws in yaw_sets:
            x = run.positions[k]
            u0, k0 = _node_path(world, x, yaws, deactivation)
            u1, k1, x1, arc1 = group_inputs(
                x, yaws, world.obstacles, world.params, leader=world.leader,
                path_world=world.path, n_rays=world.n_rays, use_circles=circles,
                deactivation=deactivation)
            assert np.array_equal(k0, k1), f"keep differs at step {k}"
            assert np.array_equal(u0, u1), f"u differs at step {k}: {np.abs(u0 - u1).max()}"
            assert np.array_equal(x1, x + u0), f"x(k + 1) != x(k) + u(k) at step {k}"
            assert np.array_equal(arc1, arc_lengths_of(x, world.path)), f"arc at step {k}"
            checked += 1
    assert checked >= 60


def test_group_inputs_names_the_robot_on_bad_state() -> None:
    m = fig6_world(Fig6Spec(eta=0.3), count=4, seed=0)
    world = world_from_mapping(m)
    x = world.positions.copy()
    x[1] = x[2]                                              # two robots at one point
    with pytest.raises(ValueError, match="robot [12]: .*origin"):
        group_inputs(x, world.yaws, world.obstacles, world.params, leader=world.leader,
                     path_world=world.path, n_rays=world.n_rays)
