"""`dynshape.distributed` on a real local Ray (two CPUs, no mock): the shards of a search run as
Ray tasks and merged give the plan of `Scenario.plan()` (3-D and planar), and `plan_many`
returns one result per scenario in order, a bad scenario's entry its exception."""

import json
from pathlib import Path

import pytest
from test_dynshape import cli, optional, sets

import dynshape
from dynshape import _native, distributed

ray = optional("ray")

# The 3-D search with a small budget of evaluations, and the planar grid coarsened.
SPATIAL = {"plan.budget_evaluations": 3000, "plan.refine_evaluations": 100}
PLANAR = {"plan.contact_step": 0.002, "plan.phi_step": 0.07, "plan.refine_evaluations": 40}


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    if ray.is_initialized():
        ray.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def without_timings(v):
    """The plan's JSON without what differs between runs: the timings (`timings`, `elapsed_s`,
    `time_s`, at any depth)."""
    if isinstance(v, dict):
        return {k: without_timings(x) for k, x in v.items() if k not in ("timings", "elapsed_s", "time_s")}
    if isinstance(v, list):
        return [without_timings(x) for x in v]
    return v


def without_shard_timings(v):
    """A shard file's JSON without its timings (the `..._s` fields) and the fingerprint of its
    content (which holds them)."""
    if isinstance(v, dict):
        return {
            k: without_shard_timings(x) for k, x in v.items() if not k.endswith("_s") and k != "content_fingerprint"
        }
    if isinstance(v, list):
        return [without_shard_timings(x) for x in v]
    return v


def plan_json(p: dynshape.Plan) -> dict:
    return without_timings(json.loads(json.dumps(p._dict)))


def test_the_shards_of_a_3d_search_as_ray_tasks_give_the_unsharded_plan():
    s = dynshape.Scenario.builtin("trifinger_peg").with_overrides(SPATIAL)
    whole = s.plan(top=3)
    merged = distributed.plan(s, shards=3, top=3)
    assert isinstance(merged, dynshape.Plan)
    assert plan_json(merged) == plan_json(whole)
    assert merged.counts == whole.counts and merged.counts["evaluated"] > 0
    assert [g.condition_number for g in merged.top] == [g.condition_number for g in whole.top]
    assert merged.best.condition_number == whole.best.condition_number > 0


def test_the_shards_of_a_planar_search_with_refinement_give_the_unsharded_plan():
    s = dynshape.Scenario.builtin("peg").with_overrides(PLANAR)
    whole = s.plan(top=3, refine=2)
    merged = distributed.plan(s, shards=2, top=3, refine=2)
    assert plan_json(merged) == plan_json(whole)
    assert len(merged.top) == 3
    assert len(merged.refined) == 2


def test_a_shard_count_that_is_not_a_positive_int_is_refused():
    s = dynshape.Scenario.builtin("peg").with_overrides(PLANAR)
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="shards="):
            distributed.plan(s, shards=bad)


def test_plan_many_returns_one_result_per_scenario_in_order_and_a_failure_as_its_exception():
    good_3d = dynshape.Scenario.builtin("trifinger_peg").with_overrides(SPATIAL)
    good_planar = dynshape.Scenario.builtin("peg").with_overrides(PLANAR)
    bad = dynshape.Scenario.builtin("peg").with_overrides({"plan.contact_step": -0.002}, validate=False)
    results = distributed.plan_many([good_3d, bad, good_planar], top=2)
    assert len(results) == 3
    assert isinstance(results[1], dynshape.ScenarioError), results[1]
    assert "contact_step" in str(results[1])
    assert results[1].field.endswith("contact_step")
    for r, s in ((results[0], good_3d), (results[2], good_planar)):
        assert isinstance(r, dynshape.Plan), r
        assert plan_json(r) == plan_json(s.plan(top=2))


def test_a_shard_is_the_file_the_command_line_writes_and_the_merge_refuses_a_missing_or_repeated_shard(tmp_path: Path):
    s = dynshape.Scenario.builtin("peg").with_overrides(PLANAR)
    ov = s._plan_arguments(None, None, None)[0]
    texts = [_native.plan_shard(s._origin, s._text, ov, i, 3) for i in range(3)]
    with pytest.raises(ValueError, match="missing: 1/3"):
        _native.merge_shards([texts[2], texts[0]])
    with pytest.raises(ValueError, match="both shard"):
        _native.merge_shards([texts[0], texts[1], texts[1]])
    assert json.loads(_native.merge_shards([texts[2], texts[0], texts[1]]))["counts"] == s.plan().counts
    cli("plan", "peg", *sets(PLANAR), "--shard", "1/3", "--out", str(tmp_path), "--quiet")
    written = json.loads((tmp_path / "shard-1-of-3.json").read_text(encoding="utf-8"))
    assert without_shard_timings(written) == without_shard_timings(json.loads(texts[1]))
