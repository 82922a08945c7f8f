"""Pure tests of lf_sim.kinematics (no ROS)."""

import builtins
import importlib
import math
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose

from lf_sim.kinematics import (KobukiLimits, UnicycleState, obstacle_contacts,
                               points_inside_obstacles, robot_contacts, step, world_to_odom)

DT = 0.02
LIM = KobukiLimits()


def run(state, v, w, seconds, limits=LIM):
    for _ in range(int(round(seconds / DT))):
        state = step(state, [v] * len(state), [w] * len(state), DT, limits)
    return state


def test_imports_without_rclpy(monkeypatch):
    real_import = builtins.__import__

    def guarded(name, *args, **kwargs):
        if name == 'rclpy' or name.startswith('rclpy.'):
            raise ImportError('rclpy is not allowed here')
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, '__import__', guarded)
    sys.modules.pop('lf_sim.kinematics', None)
    importlib.import_module('lf_sim.kinematics')


def test_linear_acceleration_limit_then_cruise():
    s = UnicycleState.at_rest([[0.0, 0.0, 0.0]])
    s = run(s, 0.7, 0.0, 1.0)
    # 0.3 m/s^2 for 1 s: v = 0.3, x = a t^2 / 2 (discrete: sum of a*dt*k*dt)
    assert_allclose(s.v, [0.3], atol=1e-12)
    n = int(1.0 / DT)
    assert_allclose(s.x, [0.3 * DT * DT * n * (n + 1) / 2], rtol=1e-9)
    s = run(s, 0.7, 0.0, 3.0)
    assert_allclose(s.v, [0.7], atol=1e-12), 'speed clipped to v_max'


def test_angular_limits():
    s = UnicycleState.at_rest([[0.0, 0.0, 0.0]])
    s = run(s, 0.0, 10.0, 2.0)
    assert_allclose(s.w, [math.pi], atol=1e-12)
    assert_allclose(s.x, [0.0], atol=1e-12)
    assert -math.pi < s.yaw[0] <= math.pi


def test_exact_arc():
    s = UnicycleState(x=[0.0], y=[0.0], yaw=[0.0], v=[0.5], w=[0.5])
    inf = KobukiLimits(a_max=math.inf, alpha_max=math.inf)
    for _ in range(100):   # half a circle of radius v / w = 1 in 100 ticks of 2 pi / 100 s
        s = step(s, [0.5], [0.5], 2.0 * math.pi / 100, inf)
    assert_allclose([s.x[0], s.y[0]], [0.0, 2.0], atol=1e-9)
    assert_allclose(s.distance, [math.pi], rtol=1e-9)


def test_nan_command_is_zero_and_bad_dt():
    s = UnicycleState.at_rest([[1.0, 2.0, 0.3]])
    s2 = step(s, [math.nan], [math.inf], DT, LIM)
    assert_allclose([s2.x[0], s2.y[0], s2.yaw[0]], [1.0, 2.0, 0.3])
    with pytest.raises(ValueError, match='dt'):
        step(s, [0.0], [0.0], 0.0, LIM)
    with pytest.raises(ValueError, match='a_max'):
        KobukiLimits(a_max=0.0)


def test_world_to_odom_starts_at_origin():
    origin = np.array([[1.0, 2.0, math.pi / 2]])
    s = UnicycleState.at_rest(origin)
    x, y, yaw = world_to_odom(s, origin)
    assert_allclose([x[0], y[0], yaw[0]], [0.0, 0.0, 0.0], atol=1e-12)
    s = run(s, 0.3, 0.0, 2.0)   # moves along +y world = +x odom
    x, y, yaw = world_to_odom(s, origin)
    assert x[0] > 0.3 and abs(y[0]) < 1e-9


def test_contacts():
    assert robot_contacts([[0, 0], [0.3, 0], [2, 0]], 0.35) == [(0, 1, pytest.approx(0.3))]
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    pts = np.array([[0.5, 0.5], [2.0, 2.0], [5.0, 5.0]])
    inside = points_inside_obstacles(pts, np.array([[5.0, 5.0, 0.1]]), [square])
    assert inside.tolist() == [True, False, True]
    assert obstacle_contacts(np.array([0.5, 0.1, 1.0]), np.array([True, False, False]),
                             0.175).tolist() == [0, 1]


def test_kobuki_limits_are_defined_once():
    """The simulator's base model, the controller's drive and their defaults: one definition."""
    from lf_nav.drive import KOBUKI, DriveLimits
    d = DriveLimits()
    for name in ("v_max", "w_max", "a_max", "alpha_max"):
        assert getattr(LIM, name) == getattr(d, name) == getattr(KOBUKI, name), name
