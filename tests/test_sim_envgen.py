"""Geometry of the Fig. 6 environment generator (lf_sim.model.envgen) against hand-made cases."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from lf_sim.model import envgen
from lf_sim.model.envgen import Fig6Spec, distance_to_polyline, fig6_circles, fig6_path


def test_straight_path_vertices():
    spec = Fig6Spec(eta=0.15, ell_s=1.0, ell_0=1.0, ell_f=500.0)
    assert_allclose(fig6_path(spec), [[0, 0], [502, 0]])
    assert spec.s_in == 1.0 and spec.s_out == 2.0 and spec.finish == 3.0


def test_corner_path_vertices():
    spec = Fig6Spec(eta=0.2, phis=(math.pi / 2, -math.pi / 2), ells=(1.5, 1.5), ell_f=10.0)
    assert_allclose(fig6_path(spec), [[0, 0], [2, 0], [2, 1.5], [13.5, 1.5]], atol=1e-12)
    assert spec.s_out == pytest.approx(5.0)


def test_straight_circles_by_hand():
    """M = 0, eta = 0.15, ell_s = 1, ell_0 = 1: centres x = 1.0, 1.2, ..., 2.0 at y = +-0.65."""
    spec = Fig6Spec(eta=0.15)
    c = fig6_circles(spec)
    xs = np.round(np.arange(6) * 0.2 + 1.0, 12)
    want = [[x, s * 0.65, 0.5] for s in (1, -1) for x in xs]
    assert_allclose(c, want, atol=1e-12)


@pytest.mark.parametrize("phis,ells", [((), ()), ((math.pi / 6,), (1.5,)),
                                       ((math.pi / 2,), (1.5,)),
                                       ((math.pi / 2, -math.pi / 2), (1.5, 1.5)),
                                       ((-math.pi / 3,), (2.0,))])
@pytest.mark.parametrize("eta", [0.105, 0.2, 0.3])
def test_big_circles_at_eta_plus_ro_and_never_closer(phis, ells, eta):
    spec = Fig6Spec(eta=eta, phis=phis, ells=ells, ell_0=1.0)
    c = fig6_circles(spec)
    big = c[c[:, 2] == 0.5]
    d = distance_to_polyline(big[:, :2], fig6_path(spec))
    # every big circle's centre is exactly eta + r_o from the path: its boundary exactly eta
    assert_allclose(d, eta + 0.5, atol=1e-7, err_msg=f"phis={phis}")
    # no obstacle of any size is closer than eta to the path
    gap = distance_to_polyline(c[:, :2], fig6_path(spec)) - c[:, 2]
    assert gap.min() >= eta - 1e-7


def test_spacing_rho_along_a_side():
    spec = Fig6Spec(eta=0.2, ell_0=3.0)
    c = fig6_circles(spec)
    left = c[c[:, 1] > 0]
    assert_allclose(np.diff(np.sort(left[:, 0])), 0.2, atol=1e-9)
    assert len(left) == 16  # 3 m / 0.2 m + 1


def test_outside_corner_arc_spacing():
    """Left 90 deg turn: the right (outside) side has an arc of radius eta + r_o about the corner
    sampled every rho of arc length."""
    eta = 0.2
    spec = Fig6Spec(eta=eta, phis=(math.pi / 2,), ells=(1.5,))
    corner = np.array([2.0, 0.0])
    c = fig6_circles(spec)
    big = c[c[:, 2] == 0.5]
    rel = big[:, :2] - corner
    on_arc = (rel[:, 0] > 1e-9) & (rel[:, 1] < -1e-9)  # strictly in the outside quadrant
    arc = rel[on_arc]
    assert_allclose(np.linalg.norm(arc, axis=1), eta + 0.5, atol=1e-9)
    ang = np.sort(np.arctan2(arc[:, 1], arc[:, 0]))
    assert_allclose(np.diff(ang) * (eta + 0.5), 0.2, atol=1e-9)
    # quarter arc of length 0.7 pi / 2 = 1.0996 m: interior samples at 0.2 .. 1.0
    assert len(arc) == 5


def test_inside_corner_trimmed():
    """Nothing on the inside of a corner comes closer than eta to the outgoing segment."""
    spec = Fig6Spec(eta=0.15, phis=(math.pi / 2,), ells=(1.5,))
    c = fig6_circles(spec)
    big = c[c[:, 2] == 0.5]
    # inside (left) row of the first segment ends where its centre is eta + r_o from x = 2
    left_first = big[(np.abs(big[:, 1] - 0.65) < 1e-9)]
    assert left_first[:, 0].max() <= 2.0 - 0.65 + 1e-9


@pytest.mark.parametrize("phi", [math.pi / 6, math.pi / 2, -math.pi / 2])
def test_corner_small_circles_by_hand(phi):
    eta = 0.15
    spec = Fig6Spec(eta=eta, phis=(phi,), ells=(1.5,))
    small = envgen.corner_circles(spec)
    assert_allclose(small[:, 2], [0.1, 0.01])
    alpha = math.pi - abs(phi)
    corner = np.array([2.0, 0.0])
    t_out = np.array([math.cos(phi), math.sin(phi)])
    bis = (t_out - np.array([1.0, 0.0]))
    bis /= np.linalg.norm(bis)
    for (x, y, r) in small:
        want = corner + (eta + r) / math.sin(alpha / 2) * bis
        assert_allclose([x, y], want, atol=1e-12)
        # boundary exactly eta from the path, on the inside (the side the path turns to)
        d = distance_to_polyline(np.array([[x, y]]), fig6_path(spec))[0]
        assert d - r == pytest.approx(eta, abs=1e-9)
        cross = 1.0 * (y - 0) - 0 * (x - 2)  # left of the incoming +x segment iff y > 0
        assert np.sign(cross) == np.sign(phi)


@pytest.mark.parametrize("bad,msg", [
    (dict(eta=0.0), "eta"), (dict(eta=0.1, phis=(0.0,), ells=(1.0,)), "phi_1"),
    (dict(eta=0.1, phis=(1.0,), ells=()), "same length"),
    (dict(eta=0.1, phis=(1.0,), ells=(0.0,)), "ell_1"), (dict(eta=0.1, ell_s=-1), "ell_s"),
])
def test_bad_spec(bad, msg):
    with pytest.raises(ValueError, match=msg):
        Fig6Spec(**bad)


def test_world_mapping_builds():
    from lf_sim.model.world import world_from_mapping
    spec = Fig6Spec(eta=0.15, phis=(math.pi / 2,), ells=(1.5,))
    w = world_from_mapping(envgen.fig6_world(spec, count=10, seed=4))
    assert len(w.robots) == 10 and w.names[w.leader] == "robot_10"
    assert w.finish_arc_length == pytest.approx(spec.s_out + 1.0)
    assert w.max_steps == envgen.default_max_steps(spec, w.params, 10)
    assert_allclose(w.circles, fig6_circles(spec))
