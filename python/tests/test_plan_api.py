"""The plan API means what the command line means: `budget=` is `--budget`, `refine=` overrides
the scenario's `plan.refine_starts` both ways, `Plan.best` is the grasp `out=` draws, and every
grasp (searched or refined) is typed and sets a scenario that re-analyses to it."""

from __future__ import annotations

import pytest

import dynshape
from test_dynshape import FAST_PLAN, cli_json, sets, without_times

#: trifinger_peg refines its 5 reported grasps by default: these keep the calls short.
SPATIAL = {"plan.refine_evaluations": 150}


def test_budget_is_the_clis_budget_and_refine_false_turns_the_scenarios_refinement_off():
    s = dynshape.Scenario.builtin("trifinger_peg").with_overrides(SPATIAL)
    assert s.to_dict()["plan"]["refine_starts"] > 0, "the built-in refines by default"
    p = s.plan(budget=2000, refine=False, top=3)
    expected = cli_json("plan", "trifinger_peg", *sets(SPATIAL), "--set", "plan.refine_starts=0",
                        "--budget", "2000", "--top", "3", "--quiet")
    assert without_times(p.to_dict()) == without_times(expected)
    assert p.counts["evaluated"] == 2000
    assert p.refined == [] and p.refinement is None and "refined" not in p.to_dict()
    assert p.best is p.top[0] and not p.best_is_refined
    assert "plan.budget_evaluations=2000" in p.scenario.overrides
    # The same budget as a text, as --budget takes it.
    assert p.to_dict()["top"] == s.plan(budget="2000", refine=False, top=3).to_dict()["top"]


def test_refine_n_refines_n_grasps_sorted_by_c_and_best_is_the_best_found_at_all(tmp_path):
    s = dynshape.Scenario.builtin("trifinger_peg")
    p = s.plan(budget=2000, refine=3, refine_evaluations=150, top=3, out=tmp_path)
    expected = cli_json("plan", "trifinger_peg", "--budget", "2000", "--refine=3",
                        "--set", "plan.refine_evaluations=150", "--top", "3", "--quiet")
    got = without_times(p.to_dict())
    assert len(got.pop("figures")) > 0 and expected.pop("figures") == []
    assert got == without_times(expected)
    assert len(p.refined) == 3 and p.refinement["settings"]["starts"] == 3
    cs = [r.condition_number for r in p.refined]
    assert cs == sorted(cs, reverse=True) and [r.rank for r in p.refined] == [1, 2, 3]
    assert sorted(r.start_rank for r in p.refined) == [1, 2, 3]
    for r in p.refined:
        assert isinstance(r, dynshape.RefinedGrasp) and isinstance(r.grasp, dynshape.SpatialGrasp)
        assert r.condition_number == pytest.approx(r.start_condition_number * (1 + r.improvement), rel=1e-12)
    best_c = max(p.top[0].condition_number, p.refined[0].condition_number)
    assert p.best.condition_number == best_c
    assert p.best_is_refined == (p.refined[0].condition_number > p.top[0].condition_number)
    # `out=` drew that grasp: its title names it, and the scenario it drew is its own.
    label = "best refined grasp" if p.best_is_refined else "best grasp"
    svgs = sorted(tmp_path.glob("*.svg"))
    assert svgs and any(f"trifinger_peg: {label}" in f.read_text() for f in svgs)
    # scenario_of works on every grasp, refined ones (and their dicts) included.
    for r in p.refined[:1]:
        a = p.scenario_of(r).analyze()
        assert a.feasible and a.condition_number == pytest.approx(r.condition_number, rel=1e-9)
        assert p.scenario_of(r.to_dict()).overrides == p.scenario_of(r).overrides


def test_a_planar_refinement_is_typed_sorted_and_best_is_what_out_draws(tmp_path):
    s = dynshape.Scenario.builtin("peg").with_overrides(FAST_PLAN)
    p = s.plan(top=3, refine=True, refine_evaluations=200, out=tmp_path)
    assert len(p.refined) == 3
    assert all(isinstance(r.grasp, dynshape.Grasp) for r in p.refined)
    cs = [r.c for r in p.refined]
    assert cs == sorted(cs, reverse=True)
    # On this grid the refinement beats the grid's best, so out= draws the refined grasp.
    assert p.refined[0].condition_number > p.top[0].condition_number
    assert p.best is p.refined[0].grasp and p.best_is_refined
    assert any("peg: best refined grasp" in f.read_text() for f in tmp_path.glob("*.svg"))
    a = p.scenario_of(p.best).analyze()
    assert a.condition_number == pytest.approx(p.best.condition_number, rel=1e-9)


def test_plan_arguments_are_checked_at_the_call():
    s = dynshape.Scenario.builtin("peg").with_overrides(FAST_PLAN)
    with pytest.raises(ValueError, match="--budget applies to spatial scenarios"):
        s.plan(budget=1000)
    with pytest.raises(TypeError, match="'5s'"):
        s.plan(budget=5.0)
    with pytest.raises(ValueError, match="refine=-1"):
        s.plan(refine=-1)
    with pytest.raises(ValueError, match="--budget 5x"):
        dynshape.Scenario.builtin("trifinger_peg").plan(budget="5x")
    with pytest.raises(TypeError, match="scenario_of takes a grasp"):
        s.plan().scenario_of(3)
