"""Direction (25)-(31): Phi shapes (Figs. 2-3), analytic derivatives vs finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from core_helpers import EXP, SIM, central_gradient
import core_oracles as orc
from lf_nav.core import potentials as pt
from lf_nav.core.geometry import phi_norm

FD = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
PAR = st.sampled_from([SIM, EXP])


def test_fig2_phi_col_shape() -> None:
    p = SIM
    assert_allclose(orc.phi_col(p.d_c, p), p.kappa1, rtol=1e-12)
    assert_allclose(orc.phi_col(p.d_n, p), p.kappa2, rtol=1e-12)
    assert_allclose(orc.phi_col(p.d_r, p), 0.0, atol=1e-15)
    assert_allclose(pt.dphi_col(p.d_r, p), 0.0, atol=1e-12)
    z = np.linspace(p.d_c, p.d_n, 2001)
    f = orc.phi_col(z, p)
    k = int(np.argmin(f))
    assert abs(z[k] - p.d_r) <= 1e-3, z[k]
    assert np.all(np.diff(f[: k + 1]) < 0) and np.all(np.diff(f[k:]) > 0), "not monotone"
    assert np.all(f >= 0)


@pytest.mark.parametrize("name", ["obs", "los"])
def test_fig3_barrier_shapes(name: str) -> None:
    p = SIM
    f, d0, dr = (orc.phi_obs, p.d_o, p.d_or) if name == "obs" else (orc.phi_los, p.d_l, p.d_lr)
    top = 0.5 * (1 / p.delta - 1 / (1 + p.delta)) ** 2
    assert_allclose(f(d0, p), top, rtol=1e-12)
    assert f(dr, p) == 0.0 and f(dr + 1.0, p) == 0.0
    z = np.linspace(d0, dr, 500)
    assert np.all(np.diff(f(z, p)) < 0)
    assert f(d0 - 0.01, p) == pytest.approx(top)       # clamped below d0, see module doc


def test_phi_coh_only_beyond_d_n_and_without_obstacles() -> None:
    p = SIM
    assert orc.phi_coh(1.5, p) == pytest.approx(0.125)
    assert orc.phi_coh(0.9, p) == 0.0
    assert orc.phi_coh(1.5, p, obstacles_detected=True) == 0.0


@FD
@given(p=PAR, u=st.floats(0.02, 0.98))
def test_scalar_derivatives_match_central_differences(p, u: float) -> None:
    h = 1e-7
    for f, df, lo, hi in [(orc.phi_col, pt.dphi_col, p.d_c, p.d_n),
                          (orc.phi_obs, pt.dphi_obs, p.d_o, p.d_or),
                          (orc.phi_los, pt.dphi_los, p.d_l, p.d_lr),
                          (orc.phi_coh, orc.dphi_coh, p.d_n, p.d_n + 1.0)]:
        z = lo + u * (hi - lo)
        fd = (f(z + h, p) - f(z - h, p)) / (2 * h)
        assert_allclose(df(z, p), fd, rtol=1e-5, atol=1e-6 * max(1.0, abs(fd)),
                        err_msg=f"{f.__name__} at z={z}")


def _vec(r: float, a: float) -> np.ndarray:
    return r * np.array([np.cos(a), np.sin(a)])


@FD
@given(p=PAR, seed=st.integers(0, 2**32 - 1))
def test_gradients_of_psi_match_central_differences(p, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x_i = rng.uniform(-0.1, 0.1, 2)
    xs = x_i + np.array([_vec(rng.uniform(p.d_c + 0.02, p.d_n - 0.02), rng.uniform(0, 7))
                         for _ in range(3)])
    g = orc.grad_psi_col(x_i, xs, p)
    fd = central_gradient(lambda y: orc.psi_col(y, xs, p), x_i)
    assert_allclose(g, fd, rtol=1e-5, atol=1e-5, err_msg="Psi_col")

    o = x_i + _vec(rng.uniform(p.d_o + 0.005, p.d_or), rng.uniform(0, 7))
    fd = central_gradient(lambda y: orc.psi_obs(y, o, p), x_i)
    assert_allclose(pt.grad_psi_obs(x_i, o, p), fd, rtol=1e-5, atol=1e-5, err_msg="Psi_obs")

    x_j = xs[0]
    t, off = rng.uniform(0.1, 0.9), rng.uniform(p.d_l + 0.005, p.d_lr) * rng.choice([-1, 1])
    line = x_j - x_i
    nrm = np.array([-line[1], line[0]]) / np.linalg.norm(line)
    o_l = x_i + t * line + off * nrm
    fd = central_gradient(lambda y: orc.psi_los(y, x_j, o_l, p), x_i)
    assert_allclose(pt.grad_psi_los(x_i, x_j, o_l, p), fd, rtol=1e-5, atol=1e-5,
                    err_msg="Psi_los")

    far = x_i + np.array([_vec(rng.uniform(p.d_n, p.d_s), rng.uniform(0, 7))
                          for _ in range(3)])
    fd = central_gradient(lambda y: orc.psi_coh(y, far, p, False), x_i)
    assert_allclose(orc.grad_psi_coh(x_i, far, p, False), fd, rtol=1e-5, atol=1e-6,
                    err_msg="Psi_coh")


@FD
@given(p=PAR, seed=st.integers(0, 2**32 - 1), with_obstacles=st.booleans())
def test_direction_is_minus_gradient_of_the_weighted_sum_26(p, seed: int,
                                                           with_obstacles: bool) -> None:
    """v = -grad(c1 Psi_col + c2 Psi_obs + c3 Psi_los + c4 Psi_coh) at x_i = 0 (FD, with the
    arg-min choices (28)-(30) held fixed)."""
    rng = np.random.default_rng(seed)
    robots = np.array([_vec(rng.uniform(p.d_c + 0.01, p.d_s * 0.9), rng.uniform(0, 7))
                       for _ in range(int(rng.integers(1, 6)))])
    pts = (np.array([_vec(rng.uniform(p.d_o + 0.01, 1.0), rng.uniform(0, 7))
                     for _ in range(30)]) if with_obstacles else np.zeros((0, 2)))
    r = np.linalg.norm(robots, axis=1)
    sig = r <= p.d_n
    v = pt.follower_direction(robots, r, sig, pts, p)
    xs = robots[sig]
    if pts.shape[0] and xs.shape[0]:      # admissible: (8) holds for the preserved links
        in_d, _, dist = orc.los_geometry(xs, pts)
        assume(np.all(dist[in_d] > p.d_l + 1e-3))
    if pts.shape[0]:
        o_obs = pts[np.argmin(np.linalg.norm(pts, axis=1))]
        tgt = orc.los_target(*orc.los_geometry(xs, pts)[::2]) if xs.shape[0] else None
    else:
        o_obs, tgt = None, None

    def psi(y):
        total = p.c1 * orc.psi_col(y, xs, p)
        if o_obs is not None:
            total += p.c2 * orc.psi_obs(y, o_obs, p)
            if tgt is not None:
                total += p.c3 * orc.psi_los(y, xs[tgt[0]], pts[tgt[1]], p)
        else:
            total += p.c4 * orc.psi_coh(y, robots, p, False)
        return total

    fd = -central_gradient(psi, np.zeros(2), h=1e-7)
    assert_allclose(v, fd, rtol=1e-4, atol=1e-5 * max(1.0, np.abs(fd).max()))


def test_j_star_is_the_neighbour_whose_los_point_is_closest_to_its_line() -> None:
    """(30) implemented by its intent (29): distance to L_ij, not ||o_ij^los||."""
    xs = np.array([[0.9, 0.0], [0.0, 0.3]])
    pts = np.array([[0.1, 0.07],       # 0.07 from L_i0, ||o|| = 0.122
                    [0.05, 0.2]])      # 0.05 from L_i1, ||o|| = 0.206
    in_d, _, dist = orc.los_geometry(xs, pts)
    j, o = orc.los_target(in_d, dist)
    assert (j, o) == (1, 1), (j, o, dist)
    assert np.linalg.norm(pts[1]) > np.linalg.norm(pts[0])     # printed (30) would pick j=0
    assert dist[o, j] == pytest.approx(phi_norm(pts[1], xs[1]))


@given(p=PAR, ang=st.floats(0, 6.3))
@settings(max_examples=50, deadline=None)
def test_signs_attract_beyond_d_r_repel_from_obstacles(p, ang: float) -> None:
    x = np.array([_vec(0.5 * (p.d_r + p.d_n), ang)])
    v = pt.follower_direction(x, np.linalg.norm(x, axis=1), np.array([True]),
                              np.zeros((0, 2)), p)
    assert v @ x[0] > 0
    o = np.array([_vec(0.5 * (p.d_o + p.d_or), ang)])
    v = pt.follower_direction(np.zeros((0, 2)), np.zeros(0), np.zeros(0, bool), o, p)
    assert v @ o[0] < 0
