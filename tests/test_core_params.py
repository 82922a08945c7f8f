"""Parameters: table, presets, validate/check (orderings, (20), assumption 4, (51)-(53))."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core_helpers import EXP, SIM, with_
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
