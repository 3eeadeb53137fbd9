"""The two front ends agree: every built-in (as `dynshape scenarios` lists them) run through the
command-line tool and through the Python package gives the same JSON for analyze, simulate, map and
plan (apart from the wall-clock fields), the same outcome, and the same refusal of bad input."""

from __future__ import annotations

import json
import subprocess

import pytest

import dynshape
from test_dynshape import cli_path, sets, without_times

#: A cheap simulation: few runs over a short horizon.
FEW_RUNS = {"disturbance.horizon_s": 0.002}
#: A small map: 3 x 3 nodes around each contact height.
SMALL_GRID = ("-0.002:0.002:0.002", "-0.002:0.002:0.002")
#: A small planar grid and a small 3-D budget, with a short refinement.
SMALL_PLAN = {
    "planar": {"plan.contact_step": 0.002, "plan.phi_step": 0.07},
    "spatial": {"plan.budget_evaluations": 2000, "plan.refine_starts": 1, "plan.refine_evaluations": 100},
}


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(cli_path()), *args], capture_output=True, text=True)


def agree(args: list, call) -> dict:
    """Run `dynshape ARGS --json` and `call()` (a Python result, or a raised ScenarioError): the
    same JSON and exit status 0 or 3, or the same error text and exit status 2. Returns the JSON."""
    p = run_cli(*args, "--json")
    try:
        result = call()
    except dynshape.ScenarioError as e:
        assert p.returncode == 2, (args, p.returncode, p.stderr)
        assert p.stderr.strip() == f"error: {e}", args
        return {}
    assert p.returncode in (0, 3), (args, p.stderr)
    expected = json.loads(p.stdout)
    assert without_times(result.to_dict()) == without_times(expected), args
    return expected


@pytest.mark.parametrize("name", dynshape.builtins())
def test_analyze_agrees_on_every_builtin(name):
    v = agree(["analyze", name], lambda: dynshape.Scenario.builtin(name).analyze())
    assert p_status(["analyze", name]) == (0 if v["feasible"] else 3)


@pytest.mark.parametrize("name", dynshape.builtins())
def test_simulate_agrees_on_every_builtin(name):
    s = dynshape.Scenario.builtin(name).with_overrides(FEW_RUNS)
    v = agree(["simulate", name, *sets(FEW_RUNS), "--runs", "4", "--seed", "3"], lambda: s.simulate(runs=4, seed=3))
    assert v["monte_carlo"]["completed_runs"] + len(v["monte_carlo"]["failed_runs"]) == 4


@pytest.mark.parametrize("name", dynshape.builtins())
def test_map_agrees_on_every_builtin(name):
    x, y = SMALL_GRID
    s = dynshape.Scenario.builtin(name)
    if s.to_dict()["dimension"] == "planar":
        fields = {}
    else:
        # A spatial scenario has no default fields in Python (the planar contact heights do not
        # apply): it names them, and the command line is given the same.
        with pytest.raises(dynshape.ScenarioError, match="needs both fields"):
            s.map(x_range=x, y_range=y)
        fields = {"x": "object.pose.position.0", "y": "object.pose.position.1"}
    flags = [a for k, v in fields.items() for a in (f"--{k}", v)]
    v = agree(["map", name, *flags, "--x-range", x, "--y-range", y], lambda: s.map(x_range=x, y_range=y, **fields))
    if not v:
        return  # a scenario whose contacts are not given as points: both refuse the default fields
    assert len(v["nodes"]) == 9
    # No feasible node is an infeasible outcome (exit 3) of the command line alike.
    feasible = any(n["feasible"] for n in v["nodes"])
    assert p_status(["map", name, *flags, "--x-range", x, "--y-range", y]) == (0 if feasible else 3)


def planning_builtins() -> list:
    return [n for n in dynshape.builtins() if dynshape.Scenario.builtin(n).to_dict().get("plan") is not None]


@pytest.mark.parametrize("name", planning_builtins())
def test_plan_agrees_on_every_builtin_that_plans(name):
    s = dynshape.Scenario.builtin(name)
    small = SMALL_PLAN[s.to_dict()["dimension"]]
    v = agree(["plan", name, *sets(small), "--top", "2", "--quiet"], lambda: s.with_overrides(small).plan(top=2))
    assert len(v["top"]) <= 2 and v["counts"]


def test_a_collision_margin_beyond_the_clearance_is_infeasible_in_both():
    margin = {"analysis.check_collisions": True, "analysis.collision_margin": -0.02}
    s = dynshape.Scenario.builtin("trifinger_peg").with_overrides(margin)
    args = ["analyze", "trifinger_peg", "--set", "analysis.check_collisions=true", "--set", "analysis.collision_margin=-0.02"]
    a = s.analyze()
    assert a.feasible is False and any("mm apart" in r.message for r in a.reasons)
    v = agree(args, lambda: a)
    assert v["feasible"] is False and v["collisions"]["least"]["colliding"] is True
    assert p_status(args) == 3


def test_a_map_past_the_work_budget_is_refused_by_both_with_the_same_message():
    # The default 21 x 21 grid under a limit of one node's work.
    limit = {"limits.max_work": 1_000_000}
    with pytest.raises(dynshape.ScenarioError) as info:
        dynshape.Scenario.builtin("hexagon").with_overrides(limit).map()
    e = info.value
    assert e.field == "--x-range, --y-range" and "--max-work" in str(e)
    p = run_cli("map", "hexagon", "--json", *sets(limit))
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.strip() == f"error: {e}"


def test_an_infeasible_grasp_is_an_infeasible_simulation_in_both():
    # Friction too low for the grasp to hold at rest: reported before any run.
    s = dynshape.Scenario.builtin("hexagon").with_overrides({"grasp.mu": 0.0})
    sim = s.simulate(runs=2)
    assert sim.feasible is False and "friction cone" in sim.reason
    p = run_cli("simulate", "hexagon", "--runs", "2", "--set", "grasp.mu=0.0", "--json")
    assert p.returncode == 3 and json.loads(p.stdout)["feasible"] is False


def p_status(args: list) -> int:
    return run_cli(*args).returncode
