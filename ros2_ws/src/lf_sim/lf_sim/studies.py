"""The paper's Sec. V parameter studies as data: cases, widths, runs, the example runs.

Pure (no ROS). The sweep engine (`lf_sim.sweep`) runs them, `lf_sim.figures` draws them, the
CLI is `lf_sim.experiment`; docs/REPRODUCTION.md says what they reproduce.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lf_nav.errors import InputError
from lf_nav.rules import echo
from lf_nav.core.extended import METHODS  # the control laws of a run: paper | extended

FIG_WIDTHS = (0.21, 0.23, 0.25, 0.30, 0.35, 0.40, 0.45, 0.50, 0.55, 0.60)
"""Passage widths 2 eta [m] of the studies (Fig. 7: 2 eta from 0.21 to 0.6)."""

CSV_FIELDS = (
    "run_id", "study", "case", "width", "eta", "seed", "deactivation", "M", "phis", "ell_0",
    "outcome", "steps", "min_fiedler", "min_robot_distance", "min_obstacle_distance",
    "min_los_clearance", "v_d_c", "v_d_o", "v_d_n", "v_los", "wall_s", "sensing", "stop",
    "checks", "method", "free_path", "clear_step", "regroup_steps",
)
"""Columns of a sweep CSV. ``stop``: why the run ended (``success``, ``no_progress``: the stuck
rule, ``budget``: max_steps); ``checks``: ``along_step`` when the violations were counted along
every step x(k) -> x(k+1) (``lf_sim.model.metrics``); both empty in rows of older CSVs.
``method``: the method label, ``paper``, ``extended`` or an ablation ``extended:TERM+...``
(docs/BEYOND.md); rows of older CSVs are ``paper``. ``free_path``: metres of free path after
the finish line (0: the paper's worlds); ``clear_step``, ``regroup_steps``: the regroup metric
(``lf_sim.model.metrics``), empty when not reached."""


SENSING_MODES = ("points", "circles")
"""Obstacle sensing of a run: ``points``, O_i sampled by rays (9), (10) and u_bar_obs over the
points (44); ``circles``, the detected circles themselves and u_bar_obs of Appendix D."""


@dataclass(frozen=True)
class Case:
    """One curve of a figure: an environment family and the deactivation mode."""

    study: str
    name: str
    label: str
    phis: tuple[float, ...] = ()
    ells: tuple[float, ...] = ()
    ell_0: float = 1.0
    deactivation: bool = True


STUDIES: dict[str, tuple[Case, ...]] = {
    # Fig. 7: straight path (M = 0), ell_0 = ell_s = 1 m, with and without deactivation
    "fig7": (
        Case("fig7", "deact", "with link deactivation"),
        Case("fig7", "no_deact", "without link deactivation", deactivation=False),
    ),
    # Fig. 8: one corner, phi_1 = pi/6 and pi/2, ell_0 = 1 and 10 m, ell_1 = 1.5 m
    "fig8": tuple(
        Case("fig8", f"phi{deg}_l0-{l0:g}", f"phi1 = {deg} deg, l0 = {l0:g} m",
             (math.radians(deg),), (1.5,), float(l0))
        for deg in (30, 90) for l0 in (1, 10)
    ),
    # Fig. 9: M = 1 (phi_1 = pi/2) and M = 2 (phi = (pi/2, -pi/2)), ell_1 = ell_2 = 1.5 m
    "fig9": (
        Case("fig9", "M1", "M = 1", (math.pi / 2,), (1.5,)),
        Case("fig9", "M2", "M = 2", (math.pi / 2, -math.pi / 2), (1.5, 1.5)),
    ),
}


def check_sensing(sensing: str) -> None:
    """InputError naming the choices unless ``sensing`` is one of ``SENSING_MODES``."""
    if sensing not in SENSING_MODES:
        raise InputError(f"sensing must be one of {', '.join(SENSING_MODES)}, got {echo(sensing)}")


def parse_method(label: str) -> tuple[str, list[str] | None]:
    """(method, terms) of a method label: ``paper``, ``extended`` (its default terms) or
    ``extended:TERM+TERM...`` (an ablation, terms of `lf_nav.core.extended.TERMS`).
    InputError (a ValueError) naming the choices."""
    from lf_nav.core.extended import TERMS, method_flags
    method, _, rest = label.partition(":")
    terms = rest.split("+") if rest else None
    if method not in METHODS or (rest and method != "extended"):
        raise InputError(f"method must be one of {', '.join(METHODS)} or "
                         f"extended:TERM+... (terms: {', '.join(TERMS)}), got {echo(label)}")
    try:
        method_flags(method, terms)
    except ValueError as e:
        raise InputError(f"method {label!r}: {e}") from None
    return method, terms


def check_method(label: str) -> None:
    """InputError naming the choices unless ``label`` is a method label (`parse_method`)."""
    parse_method(label)


def run_id(case: Case, width: float, seed: int, sensing: str = "points",
           method: str = "paper", free_path: float = 0.0) -> str:
    """Stable identifier of one sweep run (the resume key).

    Points mode with the paper's method keeps the short form ``fig7/deact/w0.300/s0``;
    circles mode inserts the mode (``fig7/deact/circles/w0.300/s0``), another method inserts
    its label before it (``fig7/deact/extended/circles/w0.300/s0``,
    ``fig8/phi90_l0-1/extended:slide/w0.350/s0``); a free path after the finish line inserts
    ``free<metres>`` (``fig7/deact/free10/w0.300/s0``).
    """
    mode = "" if sensing == "points" else f"/{sensing}"
    meth = "" if method == "paper" else f"/{method}"
    free = f"/free{free_path:g}" if free_path > 0 else ""
    return f"{case.study}/{case.name}{meth}{mode}{free}/w{width:.3f}/s{seed}"


def case_by_name(study: str, name: str) -> Case:
    """Look a case up; InputError (a ValueError) naming the choices."""
    for c in STUDIES[study]:
        if c.name == name:
            return c
    raise InputError(f"unknown case {name!r} of {study} (choices: "
                     f"{', '.join(c.name for c in STUDIES[study])})")


def case_world(case: Case, width: float, seed: int, count: int = 10,
               max_steps: int | None = None, sensing: str = "points",
               method: str = "paper", free_path: float = 0.0) -> dict[str, Any]:
    """The world mapping of one run (Fig. 6 environment, simulation preset); ``free_path``
    [m] > 0 ends the path that far after the finish line and makes it a regroup world."""
    from lf_sim.model.envgen import Fig6Spec, fig6_world
    check_sensing(sensing)
    check_method(method)
    spec = Fig6Spec(eta=width / 2.0, phis=case.phis, ells=case.ells, ell_0=case.ell_0,
                    free_path=float(free_path))
    world = fig6_world(spec, count=count, seed=seed, max_steps=max_steps)
    world["sensing"]["circles"] = sensing == "circles"
    name, terms = parse_method(method)
    if name != "paper":
        world["method"] = name
    if terms:
        world["extended_terms"] = terms
    return world


EXAMPLES = ("fig10", "sec6")
"""Single recorded runs that ``sweep --study all`` (or ``examples``) adds to a sweep directory,
for the paper's snapshot and time-series figures: ``fig10``, the Fig. 9 M = 2 world at
2 eta = 0.6 m, seed 0 (Fig. 10: "snap shots of the case where M = 2"; the paper does not give
its width; at 0.5 m seeds 0-2 got stuck at the first corner, at 0.6 m seed 0 passes); ``sec6``,
the Sec. VI world ``worlds/sec6_l_corridor.yaml`` (Figs. 11-14)."""


class MissingInputFile(InputError, FileNotFoundError):
    """An input file that is not there: bad input (`InputError`), and a FileNotFoundError as
    callers of `example_world` have always caught."""


def example_world(name: str, sec6_world: Path | None) -> Any:
    from lf_sim.model.world import load_world, world_from_mapping
    if name == "fig10":
        return world_from_mapping(case_world(case_by_name("fig9", "M2"), 0.6, 0),
                                  source="fig10: fig9/M2/w0.600/s0")
    if name == "sec6":
        path = sec6_world or default_sec6_world()
        if not path.exists():
            raise MissingInputFile(f"Sec. VI world {path} not found (pass --sec6-world)")
        return load_world(str(path))
    raise InputError(f"unknown example {name!r} (choices: {', '.join(EXAMPLES)})")


def default_sec6_world() -> Path:
    """``worlds/sec6_l_corridor.yaml`` of the checkout: under ``$LF_ROOT`` (set by
    scripts/env.sh), else found upwards from this file, else relative to the working
    directory."""
    rel = Path("worlds/sec6_l_corridor.yaml")
    roots = [Path(os.environ["LF_ROOT"])] if os.environ.get("LF_ROOT") else []
    roots += list(Path(__file__).resolve().parents)
    for root in roots:
        if (root / rel).exists():
            return root / rel
    return rel


TITLES = {
    "fig7": "Fig. 7: rate of cases without deadlock, M = 0",
    "fig8": "Fig. 8: M = 1, phi1 = pi/6 and pi/2",
    "fig9": "Fig. 9: M = 1 and 2, phi = (pi/2, -pi/2)",
}
