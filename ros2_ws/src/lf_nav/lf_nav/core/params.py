"""Parameters of the control law, the two paper presets and their validation.

Sakai, Fukushima, Matsuno, *Leader-Follower Navigation in Obstacle Environments While
Preserving Connectivity Without Data Transmission* (the paper). Symbols are the paper's:
Sec. III (d_s, d_n, d_c, d_o, d_l, u_max), Sec. IV (c1..c4, kappa1, kappa2, d_r, d_or, d_lr,
delta, d_del, eps_n, eps_c of Remark 2, u_max_leader of Remark 3), Sec. V (simulation preset),
Sec. VI (experiment preset, control period T).

Validation checks the orderings of Sec. III-IV and the conditions of the three theorems:
(20) and assumption 4 (Theorem 1), what Lemmas 4 and 5 need once (22) is checked with Remark 2's
tolerances, d_n + d_l <= d_s so that (19) can be judged from O_i (9), (51) with (20)
(Theorem 2), (52) and (53) (Theorem 3).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Params",
    "ParamSpec",
    "PARAMETER_TABLE",
    "PRESETS",
    "Violation",
    "ParameterError",
    "validate",
    "check",
    "params_from_mapping",
    "ASSUMPTION4_TOL",
    "fan_size",
    "KERNEL_DTYPE",
]

#: Tolerance of Theorem 1 assumption 4: pi / asin(d_c / (2 d_n)) is treated as an integer when
#: it is within this absolute distance of one.
ASSUMPTION4_TOL = 1e-6


@dataclass(frozen=True)
class Params:
    """All parameters of the control law (paper symbols; lengths in [m]).

    Attributes
    ----------
    d_s : float
        Maximum sensing range, (7) and (9) [m].
    d_n : float
        Maximum neighbour distance, E_n (11) [m].
    d_c : float
        Minimum inter-robot distance, (2) [m].
    d_o : float
        Minimum robot-obstacle distance, (3) [m].
    d_l : float
        Minimum line-of-sight clearance, (8) [m].
    u_max : float
        Input limit per step, (1) [m].
    u_max_leader : float
        Leader input limit u_max^l, Remark 3 [m].
    c1, c2, c3, c4 : float
        Weights of the potential (26) [-].
    kappa1, kappa2 : float
        Values of Phi_col at d_c and d_n, (27) [-].
    d_r : float
        Desired neighbour distance, minimum of Phi_col (27) [m].
    d_or : float
        Range of Phi_obs [m].
    d_lr : float
        Range of Phi_los [m].
    delta : float
        Small constant keeping Phi_obs and Phi_los finite [-].
    d_del : float
        Deactivation distance of (18) [m].
    eps_n, eps_c : float
        Tolerances of Remark 2 for the isosceles rule (22) [m].
    T : float
        Control period of the ROS stack [s] (the batch model has no time).
    u_obs_resolution : float
        Step of the grid on which (44) is discretized [m]; 0 is the exact analytic solution
        (Appendix D with radius 0).
    leader_lookahead : float
        Distance along the target path from the leader's projection to its carrot [m], clamped
        at the next vertex of the path (`leader`); must exceed u_max.
    """

    d_s: float
    d_n: float
    d_c: float
    d_o: float
    d_l: float
    u_max: float
    u_max_leader: float
    c1: float
    c2: float
    c3: float
    c4: float
    kappa1: float
    kappa2: float
    d_r: float
    d_or: float
    d_lr: float
    delta: float
    d_del: float
    eps_n: float
    eps_c: float
    T: float
    u_obs_resolution: float
    leader_lookahead: float

    @property
    def los_reach(self) -> float:
        """Distance from L_ij [m] within which obstacles get LOS-targeted rays: max(d_o, d_lr).

        Points farther than d_o from L_ij are not needed by the proof of Theorem 2, 4) (and
        never bind (48) since u_max <= d_o - d_l); up to d_lr they still shape Psi_los (29)."""
        return max(self.d_o, self.d_lr)

    @functools.cached_property
    def kernel(self) -> NDArray[np.void]:
        """The parameters as the compiled kernels take them: a read-only record array of
        shape (1,) with dtype `KERNEL_DTYPE` (every field, then ``los_reach``), built once."""
        rec = np.zeros(1, dtype=KERNEL_DTYPE)
        for name in _FIELDS:
            rec[name] = getattr(self, name)
        rec["los_reach"] = self.los_reach
        rec.setflags(write=False)
        return rec


@dataclass(frozen=True)
class ParamSpec:
    """One row of the parameter table (what a ROS node declares).

    Attributes
    ----------
    name : str
        Field name of `Params` and ROS parameter name.
    default : float
        Default value (the simulation preset, Sec. V).
    description : str
        One line, with the paper equation.
    unit : str
        Unit, e.g. ``"m"``.
    min, max : float
        Inclusive range. A field listed in `STRICTLY_POSITIVE` must also be > 0.
    """

    name: str
    default: float
    description: str
    unit: str
    min: float
    max: float


_INF = math.inf
_SIM_U_MAX = 0.01
_EXP_U_MAX = 0.04

PARAMETER_TABLE: tuple[ParamSpec, ...] = (
    ParamSpec("d_s", 2.0, "maximum sensing range, (7) and (9)", "m", 0.0, _INF),
    ParamSpec("d_n", 1.0, "maximum neighbour distance of E_n, (11)", "m", 0.0, _INF),
    ParamSpec("d_c", 0.3, "minimum inter-robot distance, (2)", "m", 0.0, _INF),
    ParamSpec("d_o", 0.1, "minimum robot-obstacle distance, (3)", "m", 0.0, _INF),
    ParamSpec("d_l", 0.05, "minimum line-of-sight clearance to obstacles, (8)", "m", 0.0, _INF),
    ParamSpec("u_max", _SIM_U_MAX, "input limit per step, (1)", "m", 0.0, _INF),
    ParamSpec("u_max_leader", 2.0 / 3.0 * _SIM_U_MAX,
              "leader input limit u_max^l, Remark 3 (<= u_max)", "m", 0.0, _INF),
    ParamSpec("c1", 0.5, "weight of Psi_col in (26)", "-", 0.0, _INF),
    ParamSpec("c2", 0.01, "weight of Psi_obs in (26)", "-", 0.0, _INF),
    ParamSpec("c3", 0.01, "weight of Psi_los in (26)", "-", 0.0, _INF),
    ParamSpec("c4", 5.0, "weight of Psi_coh in (26)", "-", 0.0, _INF),
    ParamSpec("kappa1", 10.0, "Phi_col(d_c), (27)", "-", 0.0, _INF),
    ParamSpec("kappa2", 10.0, "Phi_col(d_n), (27)", "-", 0.0, _INF),
    ParamSpec("d_r", 0.7, "desired neighbour distance, argmin of Phi_col (27)", "m", 0.0, _INF),
    ParamSpec("d_or", 0.2, "range of Phi_obs (Sec. IV-B)", "m", 0.0, _INF),
    ParamSpec("d_lr", 0.1, "range of Phi_los (Sec. IV-B)", "m", 0.0, _INF),
    ParamSpec("delta", 0.02, "keeps Phi_obs and Phi_los finite (Sec. IV-B)", "-", 0.0, _INF),
    ParamSpec("d_del", 0.25, "deactivation distance of (18); (20) needs d_del < d_c sin(pi/3)",
              "m", 0.0, _INF),
    ParamSpec("eps_n", 0.1, "tolerance on d_n for (22), Remark 2", "m", 0.0, _INF),
    ParamSpec("eps_c", 0.03, "tolerance on d_c for (22), Remark 2", "m", 0.0, _INF),
    ParamSpec("T", 0.1, "control period of the ROS stack (not used by the batch model)",
              "s", 0.0, _INF),
    ParamSpec("u_obs_resolution", 0.0,
              "grid step of s in (44); 0 = exact analytic solution (Appendix D, r = 0)",
              "m", 0.0, _INF),
    ParamSpec("leader_lookahead", 0.2,
              "leader carrot distance ahead along the path, clamped at the next vertex "
              "(> u_max)", "m", 0.0, _INF),
)

#: Fields that must be strictly positive (all except the resolution, where 0 means exact).
STRICTLY_POSITIVE = frozenset(s.name for s in PARAMETER_TABLE) - {"u_obs_resolution"}

_FIELDS = tuple(f.name for f in dataclasses.fields(Params))
assert tuple(s.name for s in PARAMETER_TABLE) == _FIELDS, "PARAMETER_TABLE must match Params"

#: Layout of `Params.kernel`, the one parameter record of the compiled kernels: every field of
#: `Params` [SI units of the table], then the derived ``los_reach`` [m]. A kernel reads
#: ``p = prm[0]`` and then ``p.d_n`` & co.
KERNEL_DTYPE = np.dtype([(name, np.float64) for name in _FIELDS] + [("los_reach", np.float64)])


def _simulation() -> Params:
    """Sec. V preset (T = 0.1 s is our choice: the paper's simulation has no time)."""
    return Params(**{s.name: s.default for s in PARAMETER_TABLE})


def _experiment() -> Params:
    """Sec. VI preset; eps_n = 0.1 d_n and eps_c = 0.1 d_c are ours (not given in Sec. VI)."""
    d_n, d_c = 0.8, 0.4
    return Params(
        d_s=1.6, d_n=d_n, d_c=d_c, d_o=0.3, d_l=0.2, u_max=_EXP_U_MAX,
        u_max_leader=2.0 / 3.0 * _EXP_U_MAX, c1=0.6, c2=0.1, c3=1.0, c4=1.0,
        kappa1=100.0, kappa2=100.0, d_r=0.7, d_or=0.4, d_lr=0.4, delta=0.02, d_del=0.3,
        eps_n=0.1 * d_n, eps_c=0.1 * d_c, T=0.5, u_obs_resolution=0.0, leader_lookahead=0.2,
    )


PRESETS: dict[str, Params] = {"simulation": _simulation(), "experiment": _experiment()}


@dataclass(frozen=True)
class Violation:
    """One broken rule.

    Attributes
    ----------
    rule : str
        Short rule identifier, e.g. ``"range.d_s"``, ``"order.d_c<d_n"``, ``"theorem3.(52)"``.
        Rules starting with ``"range."`` are never waivable.
    equation : str
        The paper's equation or section, e.g. ``"(52)"``.
    guarantee : str
        What is no longer guaranteed when the rule is broken.
    message : str
        The rule with the numbers that break it.
    severity : str
        ``"error"`` (orderings, ranges, Theorems 1-2) or ``"theorem3"`` (a warning unless strict).
    """

    rule: str
    equation: str
    guarantee: str
    message: str
    severity: str

    def __str__(self) -> str:
        """Return ``"[severity] equation rule: message -- guarantee lost: guarantee"``."""
        return (f"[{self.severity}] {self.equation} {self.rule}: {self.message}"
                f" -- guarantee lost: {self.guarantee}")


class ParameterError(ValueError):
    """Raised by `check` and `params_from_mapping`; ``violations`` holds the broken rules."""

    def __init__(self, message: str, violations: tuple[Violation, ...] = ()) -> None:
        super().__init__(message)
        self.violations = violations


_G_ALL = "the whole control law is undefined"
_G_THM1 = "Theorem 1: connectivity of G_sigma after link deactivation"
_G_OCCL = ("Theorem 1 under occlusion: robot i detects (9) every obstacle point within d_l of "
           "co{x_i, x_j, x_m} for its neighbours j, m (or the point that hides it), so it can "
           "judge (j, m) in E_n of (19) from O_i")
_G_THM2 = ("Theorem 2: conditions 1)-4), i.e. preservation of E_sigma, collision and obstacle "
           "avoidance and line of sight, along the whole step")
_G_52 = ("Theorem 3 (52): collision avoidance (33) with robots not sensed at time k, i.e. "
         "robots beyond d_s or hidden behind obstacles")
_G_53 = ("Theorem 3 (53): obstacle avoidance (34) with undetected obstacle points "
         "(beyond d_s)")


def _order(out: list[Violation], p: Params, lo: str, hi: str, eq: str, guarantee: str) -> None:
    a, b = getattr(p, lo), getattr(p, hi)
    if not a < b:
        out.append(Violation(f"order.{lo}<{hi}", eq, guarantee,
                             f"{lo} < {hi} required, got {lo}={a:g}, {hi}={b:g}", "error"))


def fan_size(params: Params) -> int:
    """Return the fewest T-bar triangles (Remark 2's bands) that can close a fan round one apex.

    The loop of Theorem 1's proof (Lemma 2, Fig. 16) is a fan of T-bar triples sharing their
    apex. With Remark 2's bands the apex angle ranges up to
    theta_max = 2 asin((d_c + eps_c) / (2 (d_n - eps_n))) (shortest legs, longest base), so a
    fan of k triangles can close once k theta_max >= 2 pi: k >= ceil(2 pi / theta_max). A group
    of at most this many robots cannot hold such a fan (it needs k + 1 robots), which keeps
    Theorem 1's loop step, the one assumption 4 serves, out of reach (docs/CONTROL_LAW.md,
    "Open problems" 1). Sec. V preset: 18 (groups of up to 18 robots); Sec. VI: 11.
    """
    ratio = (params.d_c + params.eps_c) / (2.0 * (params.d_n - params.eps_n))
    if not 0.0 < ratio < 1.0:
        return 1
    return int(math.ceil(2.0 * math.pi / (2.0 * math.asin(ratio)) - 1e-12))


def _remark2_lemmas(out: list[Violation], p: Params) -> None:
    """Append the Lemma 4 and Lemma 5 rules of `validate` (see its Notes)."""
    if p.d_c + p.eps_c > p.d_n - p.eps_n:
        out.append(Violation("theorem1.bands", "Lemmas 1 and 5, Remark 2", _G_THM1,
                             f"Lemma 5 with Remark 2 needs the bands (d_c, d_c + eps_c) and "
                             f"[d_n - eps_n, d_n] of (22) apart: d_c + eps_c <= d_n - eps_n "
                             f"required, got {p.d_c:g} + {p.eps_c:g} = {p.d_c + p.eps_c:.6g} > "
                             f"{p.d_n:g} - {p.eps_n:g} = {p.d_n - p.eps_n:.6g}", "error"))
    if not p.d_del < p.d_c:
        return                                   # (20) is already reported
    half = math.sqrt(p.d_c ** 2 - p.d_del ** 2)  # shortest half-base of a T-triple under (2)
    if p.d_n < 2.0 * half:
        return                                   # T is empty: Lemmas 4 and 5 are void
    edge = math.hypot(p.d_n - half, p.d_del)     # longest kept edge of a T-triple
    band = p.d_n - p.eps_n
    if not edge < band:
        out.append(Violation("theorem1.lemma4", "Lemma 4, Remark 2", _G_THM1,
                             f"Lemma 4 with Remark 2 needs the longest kept edge of a "
                             f"T-triple ((18), (2), (67)) below the T-bar band of (22): "
                             f"sqrt((d_n - sqrt(d_c^2 - d_del^2))^2 + d_del^2) < d_n - eps_n "
                             f"required, got sqrt(({p.d_n:g} - sqrt({p.d_c:g}^2 - "
                             f"{p.d_del:g}^2))^2 + {p.d_del:g}^2) = {edge:.6g} >= "
                             f"{p.d_n:g} - {p.eps_n:g} = {band:.6g}", "error"))
    base = p.d_c + p.eps_c
    if not base <= 2.0 * half:
        del_max = (f"d_del={p.d_del:g} > sqrt(d_c^2 - ((d_c + eps_c)/2)^2) = "
                   f"{math.sqrt(p.d_c ** 2 - base ** 2 / 4.0):.6g}" if base < 2.0 * p.d_c
                   else f"eps_c={p.eps_c:g} >= d_c: no d_del is small enough")
        out.append(Violation("theorem1.lemma5", "Lemma 5, Remark 2", _G_THM1,
                             f"Lemma 5 with Remark 2 needs no T-triple (18) under (2) on a "
                             f"T-bar base (22) shorter than d_c + eps_c, (66): d_c + eps_c <= "
                             f"2 sqrt(d_c^2 - d_del^2) required, got {p.d_c:g} + {p.eps_c:g} "
                             f"= {base:.6g} > 2 sqrt({p.d_c:g}^2 - {p.d_del:g}^2) = "
                             f"{2.0 * half:.6g} ({del_max})", "error"))


def validate(params: Params) -> list[Violation]:
    """Return every broken rule of `params` (empty list if none).

    Parameters
    ----------
    params : Params
        The parameters to check.

    Returns
    -------
    list of Violation
        Ranges of `PARAMETER_TABLE` (``range.*``, severity ``"error"``); orderings
        d_c < d_n < d_s, d_c < d_r < d_n, d_o < d_or, d_l < d_lr (Sec. III-IV); (20),
        assumption 4, Lemma 4 and Lemma 5 with Remark 2 (``theorem1.lemma4``,
        ``theorem1.lemma5``, ``theorem1.bands``) and d_n + d_l <= d_s
        (``theorem1.occlusion``) (Theorem 1); u_max_leader <= u_max and (51) (Theorem 2) --
        all ``"error"``; (52) and (53) (Theorem 3) with severity ``"theorem3"``.

    Notes
    -----
    Assumption 4 of Theorem 1 ("pi is not an integer multiple of asin(d_c / (2 d_n))") is
    broken when pi / asin(d_c / (2 d_n)) is within `ASSUMPTION4_TOL` of an integer.

    Lemmas 4 and 5 use the equalities of (22); with Remark 2's bands, T-bar drops an edge of
    length in [d_n - eps_n, d_n] and its short edge has length in (d_c, d_c + eps_c). Let
    h = sqrt(d_c^2 - d_del^2) (needs d_del < d_c, implied by (20)). A T-triple (A, B, C) of
    (18)-(19) under (2) has C at height y <= d_del over L_AB, AB <= d_n and BC >= d_c, so
    AC^2 <= (AB - sqrt(d_c^2 - y^2))^2 + y^2 <= (d_n - h)^2 + d_del^2 (increasing in AB, and
    in y: its y-derivative is 2 y AB / sqrt(d_c^2 - y^2)), with equality at AB = d_n,
    y = d_del, BC = d_c; the same for BC.
    Such a triple exists iff d_n >= 2 h (AC, BC >= d_c need AB >= 2 sqrt(d_c^2 - y^2)); the
    Lemma 4 and Lemma 5 rules are void otherwise, as T is then empty. The conditions, each
    the exact one (a configuration breaking the lemma exists when it fails):

    - ``theorem1.lemma4``: sqrt((d_n - h)^2 + d_del^2) < d_n - eps_n (no kept edge of a
      T-triple lies in T-bar's band, so (65) still rules out a T-bar triple on it).
    - ``theorem1.lemma5``: d_c + eps_c <= 2 h, i.e. d_del <= sqrt(d_c^2 - ((d_c + eps_c)/2)^2)
      (no T-triple (66) fits on a T-bar base shorter than d_c + eps_c without breaking (2)).
    - ``theorem1.bands``: d_c + eps_c <= d_n - eps_n (the second case of Lemma 5, and
      Lemma 1's "(C, A, B), (B, C, A) not in T-bar": no edge is both short and long).

    ``theorem1.occlusion``: a point within d_l of co{x_i, x_j, x_m} with ||x_ji||,
    ||x_mi|| <= d_n is within d_n + d_l of x_i (attained beyond x_j on the ray from x_i), and
    so is any obstacle point hiding it from x_i; d_n + d_l <= d_s puts both inside (9).
    """
    out: list[Violation] = []
    for spec in PARAMETER_TABLE:
        value = getattr(params, spec.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            out.append(Violation(f"range.{spec.name}", "table", _G_ALL,
                                 f"{spec.name} must be a real number, got {value!r}", "error"))
            continue
        if not math.isfinite(value):
            out.append(Violation(f"range.{spec.name}", "table", _G_ALL,
                                 f"{spec.name} must be finite, got {value!r}", "error"))
        elif spec.name in STRICTLY_POSITIVE and not value > 0.0:
            out.append(Violation(f"range.{spec.name}", "table", _G_ALL,
                                 f"{spec.name} must be > 0 [{spec.unit}], got {value:g}",
                                 "error"))
        elif not spec.min <= value <= spec.max:
            out.append(Violation(f"range.{spec.name}", "table", _G_ALL,
                                 f"{spec.name} must be in [{spec.min:g}, {spec.max:g}] "
                                 f"[{spec.unit}], got {value:g}", "error"))
    if out:
        return out  # the remaining rules need real positive numbers
    p = params
    _order(out, p, "d_c", "d_n", "(11)", _G_THM1 + "; " + _G_THM2)
    _order(out, p, "d_n", "d_s", "(11)", _G_THM2)
    _order(out, p, "d_c", "d_r", "(27)", "Phi_col (27) has its minimum inside (d_c, d_n)")
    _order(out, p, "d_r", "d_n", "(27)", "Phi_col (27) has its minimum inside (d_c, d_n)")
    _order(out, p, "d_o", "d_or", "Phi_obs", "Phi_obs is finite and decreasing on [d_o, d_or)")
    _order(out, p, "d_l", "d_lr", "Phi_los", "Phi_los is finite and decreasing on [d_l, d_lr)")
    if p.d_c >= 2.0 * p.d_n:
        out.append(Violation("order.d_c<2d_n", "Theorem 1", _G_THM1,
                             f"asin(d_c/(2 d_n)) needs d_c <= 2 d_n, got d_c={p.d_c:g}, "
                             f"d_n={p.d_n:g}", "error"))
    bound20 = p.d_c * math.sin(math.pi / 3.0)
    if not p.d_del < bound20:
        out.append(Violation("theorem1.(20)", "(20)", _G_THM1,
                             f"d_del < d_c sin(pi/3) required, got d_del={p.d_del:g} >= "
                             f"{p.d_c:g}*sin(pi/3)={bound20:.6g}", "error"))
    if p.d_c < 2.0 * p.d_n:
        ratio = math.pi / math.asin(p.d_c / (2.0 * p.d_n))
        if abs(ratio - round(ratio)) <= ASSUMPTION4_TOL:
            out.append(Violation("theorem1.assumption4", "Theorem 1 assumption 4", _G_THM1,
                                 f"pi / asin(d_c/(2 d_n)) = {ratio:.9g} is an integer (within "
                                 f"{ASSUMPTION4_TOL:g}) for d_c={p.d_c:g}, d_n={p.d_n:g}",
                                 "error"))
    _remark2_lemmas(out, p)
    reach_l = p.d_n + p.d_l
    if not reach_l <= p.d_s:
        out.append(Violation("theorem1.occlusion", "(9), Theorem 1", _G_OCCL,
                             f"d_n + d_l <= d_s required by (9) for Theorem 1 under "
                             f"occlusion, got {p.d_n:g} + {p.d_l:g} = {reach_l:.6g} > "
                             f"d_s={p.d_s:g}", "error"))
    if not p.u_max_leader <= p.u_max:
        out.append(Violation("theorem2.u_max_leader", "(1), Remark 3", _G_THM2,
                             f"u_max_leader <= u_max required, got u_max_leader="
                             f"{p.u_max_leader:g} > u_max={p.u_max:g}", "error"))
    if not p.u_max <= p.d_o - p.d_l:
        out.append(Violation("theorem2.(51a)", "(51)", _G_THM2,
                             f"u_max <= d_o - d_l required, got u_max={p.u_max:g} > "
                             f"{p.d_o:g} - {p.d_l:g} = {p.d_o - p.d_l:.6g}", "error"))
    reach = math.hypot(p.d_o, p.d_n)
    if not reach <= p.d_s:
        out.append(Violation("theorem2.(51b)", "(51)", _G_THM2,
                             f"sqrt(d_o^2 + d_n^2) <= d_s required, got sqrt({p.d_o:g}^2 + "
                             f"{p.d_n:g}^2) = {reach:.6g} > d_s={p.d_s:g}", "error"))
    if p.leader_lookahead <= p.u_max:
        out.append(Violation("leader.lookahead", "Sec. IV-B (leader)",
                             "the leader's step never passes its target point",
                             f"leader_lookahead > u_max required, got {p.leader_lookahead:g} "
                             f"<= {p.u_max:g}", "error"))
    hidden = math.sqrt(p.d_o ** 2 - p.d_l ** 2) if p.d_o > p.d_l else float("nan")
    bound52 = min(p.d_s / 2.0, hidden) - p.d_c / 2.0
    if not p.u_max <= bound52:
        out.append(Violation("theorem3.(52)", "(52)", _G_52,
                             f"u_max <= min{{d_s/2, sqrt(d_o^2 - d_l^2)}} - d_c/2 required, "
                             f"got u_max={p.u_max:g} > min{{{p.d_s / 2.0:g}, "
                             f"{hidden:.6g}}} - {p.d_c / 2.0:g} = {bound52:.6g}", "theorem3"))
    if not p.u_max <= p.d_s - p.d_o:
        out.append(Violation("theorem3.(53)", "(53)", _G_53,
                             f"u_max <= d_s - d_o required, got u_max={p.u_max:g} > "
                             f"{p.d_s:g} - {p.d_o:g} = {p.d_s - p.d_o:.6g}", "theorem3"))
    return out


def check(params: Params, *, outside_guarantees: bool = False,
          strict: bool = False) -> list[Violation]:
    """Validate and raise on errors; return the remaining warnings.

    Parameters
    ----------
    params : Params
        The parameters to check.
    outside_guarantees : bool
        If True, broken orderings and Theorem 1-2 conditions become warnings (the caller runs
        outside the guarantees on purpose). ``range.*`` violations always raise.
    strict : bool
        If True, broken Theorem 3 conditions (52), (53) raise (this wins over
        `outside_guarantees`).

    Returns
    -------
    list of Violation
        The violations that did not raise (warnings).

    Raises
    ------
    ParameterError
        Listing every violation that is an error under the chosen mode.
    """
    raised: list[Violation] = []
    warned: list[Violation] = []
    for v in validate(params):
        if v.rule.startswith("range."):
            raised.append(v)
        elif v.severity == "theorem3":
            (raised if strict else warned).append(v)
        else:
            (warned if outside_guarantees else raised).append(v)
    if raised:
        raise ParameterError("invalid parameters:\n  " + "\n  ".join(map(str, raised)),
                             tuple(raised))
    return warned


def params_from_mapping(mapping: Mapping[str, Any], base: Params | None = None) -> Params:
    """Return `base` (default: the simulation preset) with the values of `mapping` replaced.

    Parameters
    ----------
    mapping : Mapping[str, Any]
        Paper symbol -> value (int or float; numeric strings are accepted, bool is not).
    base : Params, optional
        Starting point, default ``PRESETS["simulation"]``.

    Returns
    -------
    Params
        Not validated; call `check` on it.

    Raises
    ------
    ParameterError
        For an unknown name or a value that is not a real number; the message names the field.
    """
    base = PRESETS["simulation"] if base is None else base
    updates: dict[str, float] = {}
    for name, value in mapping.items():
        if name not in _FIELDS:
            raise ParameterError(f"unknown parameter {name!r}; known: {', '.join(_FIELDS)}")
        if isinstance(value, bool):
            raise ParameterError(f"parameter {name!r} must be a real number, got bool {value!r}")
        try:
            updates[name] = float(value)
        except (TypeError, ValueError):
            raise ParameterError(
                f"parameter {name!r} must be a real number, got {value!r}") from None
    return dataclasses.replace(base, **updates)
