"""The extended method end to end in the batch simulator (docs/BEYOND.md).

One regression world where the paper's method gets stuck at a corner and the extended method
passes: the Fig. 8 world with phi_1 = 90 deg, ell_0 = 1 m, 2 eta = 0.40 m, seed 0 (the paper
passes 1 run of 30 there, docs/results/fig8.csv). Both runs are checked along every step.
And the second corner of Fig. 9, M = 2, 2 eta = 0.40 m, seed 0, where the paper (0 of 30) and
the extended method without DETOUR get stuck with a follower pinned to the inner corner and
DETOUR passes.
"""

from __future__ import annotations

import pytest

from lf_sim.model.batch import simulate
from lf_sim.model.world import world_from_mapping
from lf_sim.studies import case_by_name, case_world, run_id

CASE = case_by_name("fig8", "phi90_l0-1")


@pytest.mark.parametrize("sensing", ["points", "circles"])
def test_corner_where_the_paper_gets_stuck_and_extended_passes(sensing: str) -> None:
    paper = world_from_mapping(case_world(CASE, 0.40, 0, sensing=sensing))
    ext = world_from_mapping(case_world(CASE, 0.40, 0, sensing=sensing, method="extended"))
    assert (paper.method, ext.method) == ("paper", "extended")
    a = simulate(paper, record=False).metrics
    b = simulate(ext, record=False).metrics
    assert a["outcome"] == "stuck" and a["stop"] == "no_progress"
    assert b["outcome"] == "success"
    for m in (a, b):
        assert m["along_step"] and m["min_fiedler"] > 0.0
    assert b["violations"] == {"d_c": 0, "d_o": 0, "d_n": 0, "los": 0}


def test_second_corner_where_only_detour_passes() -> None:
    case = case_by_name("fig9", "M2")
    runs = {m: simulate(world_from_mapping(case_world(case, 0.40, 0, method=m)),
                        record=False).metrics
            for m in ("paper", "extended:slide+close+compact+margin+turn", "extended")}
    assert runs["paper"]["outcome"] == "stuck"
    assert runs["extended:slide+close+compact+margin+turn"]["outcome"] == "stuck"
    assert runs["extended"]["outcome"] == "success"
    for m in runs.values():
        assert m["along_step"] and m["min_fiedler"] > 0.0
        assert m["violations"]["d_c"] == m["violations"]["d_n"] == m["violations"]["los"] == 0
    assert runs["extended"]["violations"]["d_o"] == 0


def test_method_labels_and_run_ids() -> None:
    """The paper keeps its run ids (resume of old CSVs); other methods insert their label."""
    assert run_id(CASE, 0.4, 3) == "fig8/phi90_l0-1/w0.400/s3"
    assert run_id(CASE, 0.4, 3, "circles", "extended") == \
        "fig8/phi90_l0-1/extended/circles/w0.400/s3"
    assert run_id(CASE, 0.4, 3, method="extended:slide+close", free_path=10) == \
        "fig8/phi90_l0-1/extended:slide+close/free10/w0.400/s3"
    w = case_world(CASE, 0.4, 0, method="extended:slide+wait")
    assert w["method"] == "extended" and w["extended_terms"] == ["slide", "wait"]
    with pytest.raises(ValueError, match="unknown extended term 'warp'"):
        case_world(CASE, 0.4, 0, method="extended:warp")
    with pytest.raises(ValueError, match="method must be one of"):
        case_world(CASE, 0.4, 0, method="paper:slide")
