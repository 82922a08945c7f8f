"""Parameters: table, presets, validate/check (orderings, (20), assumption 4, Lemmas 4-5 with
Remark 2, occlusion (9), (51)-(53))."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from core_helpers import EXP, SIM, pairwise, with_
from core_oracles import in_T, in_T_bar, triple_geometry
from lf_nav.core.params import (PARAMETER_TABLE, PRESETS, ParameterError, Params, check,
                                params_from_mapping, validate)


def rules(p: Params) -> set[str]:
    return {v.rule for v in validate(p)}


def test_table_has_one_row_per_field_and_defaults_are_the_simulation_preset() -> None:
    names = [f.name for f in dataclasses.fields(Params)]
    assert [s.name for s in PARAMETER_TABLE] == names
    for s in PARAMETER_TABLE:
        assert getattr(SIM, s.name) == s.default, s.name
        assert s.description and s.unit and s.min <= s.default <= s.max, s


def test_simulation_preset_is_sec_v() -> None:
    expect = dict(d_s=2, d_n=1, d_c=0.3, d_o=0.1, d_l=0.05, u_max=0.01, c1=0.5, c2=0.01,
                  c3=0.01, c4=5, kappa1=10, kappa2=10, d_r=0.7, d_or=0.2, d_lr=0.1,
                  delta=0.02, d_del=0.25, eps_n=0.1, eps_c=0.03)
    for k, v in expect.items():
        assert getattr(SIM, k) == pytest.approx(v), k
    assert SIM.u_max_leader == pytest.approx(2 / 3 * 0.01)
    assert SIM.u_obs_resolution == 0.0 and SIM.leader_lookahead > SIM.u_max


def test_experiment_preset_is_sec_vi() -> None:
    expect = dict(d_s=1.6, d_n=0.8, d_c=0.4, d_o=0.3, d_l=0.2, u_max=0.04, c1=0.6, c2=0.1,
                  c3=1, c4=1, kappa1=100, kappa2=100, d_r=0.7, d_or=0.4, d_lr=0.4,
                  delta=0.02, d_del=0.3, T=0.5, eps_n=0.08, eps_c=0.04)
    for k, v in expect.items():
        assert getattr(EXP, k) == pytest.approx(v), k
    assert EXP.u_max_leader == pytest.approx(2 / 3 * 0.04)


@pytest.mark.parametrize("name,bound", [("simulation", -0.0633975), ("experiment", 0.0236068)])
def test_both_presets_break_only_52(name: str, bound: float) -> None:
    """Hand check (docs/CONTROL_LAW.md): both presets meet everything except (52)."""
    vs = validate(PRESETS[name])
    assert [v.rule for v in vs] == ["theorem3.(52)"], [str(v) for v in vs]
    v = vs[0]
    assert v.severity == "theorem3" and v.equation == "(52)"
    assert f"{bound:.6g}" in v.message, v.message
    assert "hidden behind obstacles" in v.guarantee
    warned = check(PRESETS[name])
    assert [w.rule for w in warned] == ["theorem3.(52)"]
    with pytest.raises(ParameterError, match=r"\(52\)"):
        check(PRESETS[name], strict=True)


def test_52_bound_by_hand() -> None:
    sim = min(2 / 2, math.sqrt(0.1 ** 2 - 0.05 ** 2)) - 0.3 / 2
    exp = min(1.6 / 2, math.sqrt(0.3 ** 2 - 0.2 ** 2)) - 0.4 / 2
    assert sim == pytest.approx(-0.0633975, abs=1e-7) and sim < 0.01
    assert exp == pytest.approx(0.0236068, abs=1e-7) and exp < 0.04


@pytest.mark.parametrize("changes,rule,eq", [
    (dict(d_n=2.5), "order.d_n<d_s", "(11)"),
    (dict(d_n=0.25), "order.d_c<d_n", "(11)"),
    (dict(d_r=0.2), "order.d_c<d_r", "(27)"),
    (dict(d_r=1.1), "order.d_r<d_n", "(27)"),
    (dict(d_or=0.1), "order.d_o<d_or", "Phi_obs"),
    (dict(d_lr=0.04), "order.d_l<d_lr", "Phi_los"),
    (dict(d_del=0.26), "theorem1.(20)", "(20)"),
    (dict(d_c=2 * math.sin(math.pi / 20)), "theorem1.assumption4", "Theorem 1 assumption 4"),
    (dict(u_max=0.06, u_max_leader=0.04), "theorem2.(51a)", "(51)"),
    (dict(d_s=1.0, d_n=0.999), "theorem2.(51b)", "(51)"),
    (dict(u_max_leader=0.02), "theorem2.u_max_leader", "(1), Remark 3"),
    (dict(leader_lookahead=0.005), "leader.lookahead", "Sec. IV-B (leader)"),
    (dict(eps_n=0.14), "theorem1.lemma4", "Lemma 4, Remark 2"),
    (dict(eps_c=0.035), "theorem1.lemma5", "Lemma 5, Remark 2"),
    (dict(d_del=0.2506), "theorem1.lemma5", "Lemma 5, Remark 2"),
    (dict(eps_n=0.69), "theorem1.bands", "Lemmas 1 and 5, Remark 2"),
    (dict(d_s=1.04), "theorem1.occlusion", "(9), Theorem 1"),
])
def test_each_rule_names_equation_and_numbers(changes, rule, eq) -> None:
    p = with_(SIM, **changes)
    vs = {v.rule: v for v in validate(p)}
    assert rule in vs, f"{rule} not reported for {changes}: {list(vs)}"
    v = vs[rule]
    assert v.equation == eq and v.severity == "error" and v.guarantee
    value = next(iter(changes.values()))          # the value that breaks the rule
    assert f"{value:g}" in v.message or f"{value:.6g}" in v.message, v.message
    with pytest.raises(ParameterError) as err:
        check(p)
    assert rule in str(err.value)
    warned = check(p, outside_guarantees=True)
    assert rule in {w.rule for w in warned}


def test_20_message_has_the_bound() -> None:
    v = [v for v in validate(with_(SIM, d_del=0.26)) if v.rule == "theorem1.(20)"][0]
    assert "0.259808" in v.message and "Theorem 1" in v.guarantee


def test_53_is_a_theorem3_warning() -> None:
    p = with_(SIM, d_o=1.95, d_or=2.0, u_max=0.06, u_max_leader=0.04)
    vs = {v.rule: v for v in validate(p)}
    assert vs["theorem3.(53)"].severity == "theorem3"
    assert "undetected obstacle points" in vs["theorem3.(53)"].guarantee
    assert "0.05" in vs["theorem3.(53)"].message


@pytest.mark.parametrize("field,value", [("d_s", -1.0), ("d_n", 0.0), ("c1", math.nan),
                                         ("u_obs_resolution", -0.1), ("T", math.inf)])
def test_range_errors_are_never_waived(field: str, value: float) -> None:
    p = with_(SIM, **{field: value})
    assert f"range.{field}" in rules(p)
    with pytest.raises(ParameterError, match=field):
        check(p, outside_guarantees=True)


def test_params_from_mapping() -> None:
    p = params_from_mapping({"d_s": 3, "u_max": "0.02"})
    assert p.d_s == 3.0 and p.u_max == 0.02 and p.d_n == SIM.d_n
    assert params_from_mapping({}, base=EXP) == EXP
    with pytest.raises(ParameterError, match="'d_x'"):
        params_from_mapping({"d_x": 1.0})
    with pytest.raises(ParameterError, match="'d_s'"):
        params_from_mapping({"d_s": "far"})
    with pytest.raises(ParameterError, match="'d_s'"):
        params_from_mapping({"d_s": True})


@settings(max_examples=300, deadline=None)
@given(u_max=st.floats(1e-4, 0.2), d_o=st.floats(0.06, 0.19), d_l=st.floats(0.001, 0.049))
def test_theorem_rules_match_their_formulas(u_max: float, d_o: float, d_l: float) -> None:
    """(51a), (52), (53) are reported exactly when their inequality fails."""
    p = with_(SIM, u_max=u_max, u_max_leader=min(SIM.u_max_leader, u_max), d_o=d_o, d_l=d_l,
              leader_lookahead=1.0)
    r = rules(p)
    assert ("theorem2.(51a)" in r) == (u_max > d_o - d_l)
    b52 = min(p.d_s / 2, math.sqrt(d_o ** 2 - d_l ** 2)) - p.d_c / 2
    assert ("theorem3.(52)" in r) == (u_max > b52)
    assert ("theorem3.(53)" in r) == (u_max > p.d_s - d_o)


# ------------------------------------------------- Theorem 1 with Remark 2's tolerances
def _half(p: Params) -> float:
    """Shortest half-base sqrt(d_c^2 - d_del^2) of a T-triple (18) under (2) [m]."""
    return math.sqrt(p.d_c ** 2 - p.d_del ** 2)


def _violation(p: Params, rule: str):
    return next(v for v in validate(p) if v.rule == rule)


@pytest.mark.parametrize("name,edge,band,base,two_half,reach", [
    ("simulation", 0.870826, 0.9, 0.33, 0.331662, 1.05),
    ("experiment", 0.613742, 0.72, 0.44, 0.529150, 1.0),
])
def test_presets_meet_lemma4_lemma5_and_occlusion(name, edge, band, base, two_half,
                                                  reach) -> None:
    """The figures of the Sec. V and Sec. VI presets (reply of issue 10, part 4)."""
    p = PRESETS[name]
    assert not rules(p) & {"theorem1.lemma4", "theorem1.lemma5", "theorem1.bands",
                           "theorem1.occlusion"}
    h = _half(p)
    assert math.hypot(p.d_n - h, p.d_del) == pytest.approx(edge, abs=1e-6)
    assert p.d_n - p.eps_n == pytest.approx(band) and edge < band               # Lemma 4
    assert p.d_c + p.eps_c == pytest.approx(base) and 2 * h == pytest.approx(two_half, abs=1e-6)
    assert base < two_half and base <= band                                     # Lemma 5
    assert p.d_n + p.d_l == pytest.approx(reach) and reach <= p.d_s             # occlusion


def test_lemma4_and_lemma5_messages_have_the_bound_and_the_numbers() -> None:
    v4 = _violation(with_(SIM, eps_n=0.14), "theorem1.lemma4")
    assert "Lemma 4" in v4.message and "0.870826 >= 1 - 0.14 = 0.86" in v4.message, v4.message
    assert v4.severity == "error" and "Theorem 1" in v4.guarantee
    v5 = _violation(with_(SIM, eps_c=0.035), "theorem1.lemma5")
    assert "Lemma 5" in v5.message and "0.335 > 2 sqrt(0.3^2 - 0.25^2) = 0.331662" in v5.message
    assert "sqrt(d_c^2 - ((d_c + eps_c)/2)^2) = 0.248885" in v5.message, v5.message
    assert "eps_c=0.4 >= d_c" in _violation(with_(SIM, eps_c=0.4), "theorem1.lemma5").message
    vo = _violation(with_(SIM, d_s=1.04), "theorem1.occlusion")
    assert "(9)" in vo.message and "1 + 0.05 = 1.05 > d_s=1.04" in vo.message, vo.message
    assert "occlusion" in vo.guarantee


def test_lemma4_broken_lets_a_T_bar_triple_drop_the_kept_edge_of_a_T_triple() -> None:
    """eps_n = 0.14: (A, B, C) in T drops AB, and (A, C, D) in T-bar drops AC as well."""
    a, b, c = np.zeros(2), np.array([1.0, 0.0]), np.array([0.83, 0.249])
    ang = math.atan2(c[1], c[0]) + math.pi / 2
    d = 0.315 * np.array([math.cos(ang), math.sin(ang)])
    dist = pairwise(np.stack([a, b, c, d]))[np.triu_indices(4, 1)]
    assert dist.min() >= SIM.d_c, dist                       # (2)
    broken = with_(SIM, eps_n=0.14)
    assert "theorem1.lemma4" in rules(broken)
    for p in (SIM, broken):
        assert in_T(a, b, c, p)
    assert in_T_bar(a, c, d, broken)                         # Lemma 4's conclusion fails
    assert not in_T_bar(a, c, d, SIM) and not in_T_bar(c, a, d, SIM)


def test_lemma5_broken_lets_a_T_triple_drop_the_short_edge_of_a_T_bar_triple() -> None:
    """eps_c = 0.035: (A, B, C) in T-bar with AC = 0.334, and (A, C, C') in T."""
    a, c, c2 = np.zeros(2), np.array([0.334, 0.0]), np.array([0.167, 0.2499])
    b = np.array([0.167, -math.sqrt(0.95 ** 2 - 0.167 ** 2)])
    dist = pairwise(np.stack([a, b, c, c2]))[np.triu_indices(4, 1)]
    assert dist.min() >= SIM.d_c, dist                       # (2)
    broken = with_(SIM, eps_c=0.035)
    assert "theorem1.lemma5" in rules(broken)
    assert in_T_bar(a, b, c, broken) and in_T(a, c, c2, broken)   # Lemma 5's conclusion fails
    assert not in_T_bar(a, b, c, SIM)          # the preset's T-bar bases are < 0.33 < 0.3317


def test_bands_broken_makes_one_edge_both_short_and_long() -> None:
    """eps_n = 0.69: AC = 0.32 is the short edge of (A, B, C) and the long one of (A, C, D)."""
    a, c = np.zeros(2), np.array([0.32, 0.0])
    b = np.array([0.16, -math.sqrt(0.95 ** 2 - 0.16 ** 2)])
    x = (0.31 ** 2 - 0.32 ** 2 + 0.32 ** 2) / (2 * 0.32)     # |AD| = 0.31, |CD| = 0.32
    d = np.array([x, math.sqrt(0.31 ** 2 - x ** 2)])
    dist = pairwise(np.stack([a, b, c, d]))[np.triu_indices(4, 1)]
    assert dist.min() >= SIM.d_c, dist
    broken = with_(SIM, eps_n=0.69)
    assert "theorem1.bands" in rules(broken)
    assert in_T_bar(a, b, c, broken) and in_T_bar(a, c, d, broken)
    assert in_T_bar(a, b, c, SIM) and not in_T_bar(a, c, d, SIM)


def _collision_free_T(ab, t, y, p: Params):
    """Return ok, AC, BC for A = 0, B = (ab, 0), C = (t, y).

    ok: (A, B, C) or (B, A, C) in T by `triple_geometry`, all three edges in [d_c, d_n]
    ((2) and (19) without obstacles)."""
    x_ji = np.stack([ab, np.zeros_like(ab)], axis=-1)
    x_mi = np.stack([t, y], axis=-1)
    t_ijm, t_jim, _, _, bc = triple_geometry(x_ji, x_mi, p)
    ac = np.hypot(t, y)
    edges = np.stack([ab, ac, bc])
    ok = (t_ijm | t_jim) & np.all((edges >= p.d_c) & (edges <= p.d_n), axis=0)
    return ok, ac, bc


def _mix(rng: np.random.Generator, n: int, lo: float, hi: float, near_hi: float) -> np.ndarray:
    """Half uniform on [lo, hi], half uniform on [hi - near_hi, hi]."""
    u = rng.uniform(lo, hi, n)
    u[: n // 2] = hi - rng.uniform(0.0, near_hi, n // 2)
    return u


@settings(max_examples=150, deadline=None)
@given(d_n=st.floats(0.3, 3.0), c=st.floats(0.1, 0.7), dl=st.floats(0.05, 0.999),
       en=st.floats(0.005, 0.5), seed=st.integers(0, 2 ** 32 - 1))
def test_lemma4_rule_iff_a_T_triple_edge_reaches_the_T_bar_band(d_n, c, dl, en, seed) -> None:
    """theorem1.lemma4 is reported iff a T-triple's kept edge reaches [d_n - eps_n, d_n].

    Collision-free T-triples by `triple_geometry`: the extremal one (AB = d_n, C at height
    d_del, BC = d_c) is in the band when the rule is reported, none of 4000 sampled ones (nor
    it) when not; no sampled edge exceeds the bound."""
    d_c = c * d_n
    p = with_(SIM, d_s=3 * d_n, d_n=d_n, d_c=d_c, d_del=dl * d_c * math.sin(math.pi / 3),
              eps_n=en * d_n, eps_c=0.01 * d_c)
    h = _half(p)
    sup = math.hypot(d_n - h, p.d_del)
    assume(abs(d_n - 2 * h) > 1e-6 * d_n and abs(d_n - p.eps_n - sup) > 1e-6 * d_n)
    rng = np.random.default_rng(seed)
    n = 4000
    ab = _mix(rng, n, d_c, d_n, 0.02 * d_n)
    y = _mix(rng, n, 0.0, p.d_del, 0.02 * p.d_del) * rng.choice([-1.0, 1.0], n)
    t = ab * rng.uniform(0.0, 1.0, n)
    t[: n // 2] = ab[: n // 2] - rng.uniform(0.0, 1.05 * d_c, n // 2)      # C near B
    y_w = p.d_del * (1 - 1e-9)                                           # extremal triple
    ab = np.append(ab, d_n)
    t = np.append(t, d_n - math.sqrt(d_c ** 2 - y_w ** 2) * (1 + 1e-9))
    y = np.append(y, y_w)
    ok, ac, bc = _collision_free_T(ab, t, y, p)
    longest = np.maximum(ac, bc)[ok]
    assert np.all(longest <= sup + 1e-12), (longest.max(), sup)        # the bound holds
    in_band = bool(np.any(longest >= d_n - p.eps_n))
    assert ("theorem1.lemma4" in rules(p)) == in_band, (p, sup, longest.max(initial=0.0))


@settings(max_examples=150, deadline=None)
@given(d_c=st.floats(0.1, 1.0), dl=st.floats(0.05, 0.999), ec=st.floats(0.001, 0.9),
       seed=st.integers(0, 2 ** 32 - 1))
def test_lemma5_rule_iff_a_T_triple_fits_on_a_T_bar_base(d_c, dl, ec, seed) -> None:
    """theorem1.lemma5 is reported iff a T-triple fits on a base in (d_c, d_c + eps_c).

    Collision-free T-triples (A, C, C') by `triple_geometry` with AC in T-bar's short band:
    the extremal one (C' at height d_del, AC' = CC' = d_c) when the rule is reported, none of
    4000 sampled ones (nor it) when not."""
    p = with_(SIM, d_s=10 * d_c, d_n=3.5 * d_c, d_c=d_c, d_r=2 * d_c,
              d_del=dl * d_c * math.sin(math.pi / 3), eps_n=0.35 * d_c, eps_c=ec * d_c)
    h = _half(p)
    assume(abs(d_c + p.eps_c - 2 * h) > 1e-6 * d_c)
    rng = np.random.default_rng(seed)
    n = 4000
    hi = d_c + p.eps_c
    base = _mix(rng, n, d_c, hi, 0.01 * p.eps_c)
    y = _mix(rng, n, 0.0, p.d_del, 0.01 * p.d_del) * rng.choice([-1.0, 1.0], n)
    t = base * rng.uniform(0.0, 1.0, n)
    t[: n // 2] = base[: n // 2] * rng.uniform(0.45, 0.55, n // 2)
    y_w = p.d_del * (1 - 1e-9)                                           # extremal triple
    b_w = 2 * math.sqrt(d_c ** 2 - y_w ** 2) * (1 + 1e-9)
    base, t, y = np.append(base, b_w), np.append(t, b_w / 2), np.append(y, y_w)
    ok, _, _ = _collision_free_T(base, t, y, p)
    fits = bool(np.any(ok & (base > d_c) & (base < hi)))
    assert ("theorem1.lemma5" in rules(p)) == fits, (p, hi, 2 * h)


@settings(max_examples=150, deadline=None)
@given(d_n=st.floats(0.2, 3.0), dl=st.floats(0.001, 1.0), ds=st.floats(1.0, 2.5),
       seed=st.integers(0, 2 ** 32 - 1))
def test_occlusion_rule_iff_a_point_near_a_neighbour_segment_is_beyond_d_s(d_n, dl, ds,
                                                                         seed) -> None:
    """theorem1.occlusion is reported iff a point near a neighbour segment is beyond d_s.

    Points within d_l of L_jm, ||x_ji||, ||x_mi|| <= d_n (sampled, and the extremal one
    beyond x_j = (d_n, 0)); none is farther than d_n + d_l from x_i."""
    p = with_(SIM, d_n=d_n, d_l=dl * d_n, d_s=ds * d_n)
    assume(abs(d_n + p.d_l - p.d_s) > 1e-6 * d_n)
    rng = np.random.default_rng(seed)
    n = 4000

    def in_disc() -> np.ndarray:
        r = d_n * np.sqrt(rng.uniform(0.0, 1.0, n))
        r[: n // 2] = d_n
        a = rng.uniform(0.0, 2 * np.pi, n)
        return np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)

    x_j, x_m = in_disc(), in_disc()
    lam = rng.uniform(0.0, 1.0, (n, 1))
    lam[: n // 4] = 0.0
    rho = p.d_l * np.sqrt(rng.uniform(0.0, 1.0, (n, 1)))
    phi = rng.uniform(0.0, 2 * np.pi, (n, 1))
    q = x_j + lam * (x_m - x_j) + rho * np.hstack([np.cos(phi), np.sin(phi)])
    q = np.vstack([q, [[d_n + p.d_l, 0.0]]])                 # beyond x_j = (d_n, 0)
    r_q = np.linalg.norm(q, axis=1)
    assert r_q.max() <= d_n + p.d_l + 1e-12
    assert ("theorem1.occlusion" in rules(p)) == bool(np.any(r_q > p.d_s))


def test_kernel_record_holds_every_parameter_once() -> None:
    """`Params.kernel`: the one typed record the compiled kernels read, built once per Params."""
    from lf_nav.core.params import KERNEL_DTYPE
    for p in PRESETS.values():
        rec = p.kernel
        assert rec.dtype == KERNEL_DTYPE and rec.shape == (1,)
        assert rec is p.kernel                                   # built once
        assert not rec.flags.writeable
        for f in dataclasses.fields(p):
            assert rec[f.name][0] == getattr(p, f.name), f.name
        assert rec["los_reach"][0] == max(p.d_o, p.d_lr) == p.los_reach
        q = dataclasses.replace(p, d_o=p.d_o * 0.9)
        assert q.kernel["d_o"][0] == q.d_o and p.kernel["d_o"][0] == p.d_o
