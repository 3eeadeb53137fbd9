"""Validation at the call: overrides are checked when given and the error names the field the
user wrote; map() of a spatial scenario asks for its fields; simulate writes its runs and reads
them back as arrays; malformed arguments raise clear errors, not RecursionError or AttributeError."""

from __future__ import annotations

import json

import numpy as np
import pytest

import dynshape
from test_dynshape import cli, optional


def test_a_bad_value_is_refused_by_with_overrides_naming_the_field_written():
    s = dynshape.Scenario.builtin("hexagon")
    with pytest.raises(dynshape.ScenarioError) as e:
        s.with_overrides({"grasp.mu": -1})
    assert e.value.field == "grasp.mu"
    assert "field `grasp.mu` (at `grasp.contacts.0.mu`)" in str(e.value).splitlines()[0]
    assert e.value.fix
    # A field the library names as written keeps its own message (the command line's).
    with pytest.raises(dynshape.ScenarioError) as e2:
        s.with_overrides({"grasp.contacts.0.mu": -1})
    assert e2.value.field == "grasp.contacts.0.mu"
    p = cli("analyze", "hexagon", "--set", "grasp.contacts.0.mu=-1", expect=2)
    assert p.stderr.strip() == f"error: {e2.value}".strip()
    # validate=False defers the check to the command, as before.
    deferred = s.with_overrides({"grasp.mu": -1}, validate=False)
    with pytest.raises(dynshape.ScenarioError, match="grasp.contacts.0.mu"):
        deferred.analyze()


def test_malformed_arguments_raise_clear_errors():
    s = dynshape.Scenario.builtin("hexagon")
    with pytest.raises(TypeError, match="takes a dict"):
        s.with_overrides(["grasp.mu=0.5"])
    with pytest.raises(TypeError, match="dotted path"):
        s.with_overrides({3: 0.5})
    deep: dict = {}
    cur = deep
    for _ in range(500):
        cur["a"] = {}
        cur = cur["a"]
    with pytest.raises(dynshape.ScenarioError, match="nested more than"):
        dynshape.Scenario.from_dict(deep)
    with pytest.raises(dynshape.ScenarioError, match="nested more than"):
        s.with_overrides({"grasp.mu": deep})


def test_map_of_a_spatial_scenario_needs_its_fields():
    s = dynshape.Scenario.builtin("trifinger_peg")
    with pytest.raises(dynshape.ScenarioError, match="needs both fields") as e:
        s.map()
    assert "object.pose.position.0" in e.value.fix or "object.pose.position.0" in str(e.value)
    m = s.map(x="object.pose.position.0", x_range=(-0.002, 0.002, 0.002),
              y="object.pose.position.1", y_range=(-0.002, 0.002, 0.002))
    assert m.condition_number.shape == (3, 3) and m.x_field == "object.pose.position.0"
    # A planar scenario keeps the paper's defaults (Fig. 5's 21 x 21 contact heights).
    planar = dynshape.Scenario.builtin("hexagon").map(x_range=(-0.003, 0.003, 0.003), y_range=(-0.003, 0.003, 0.003))
    assert planar.x_field == "grasp.contacts.0.point.1"


def test_simulate_writes_its_runs_and_reads_them_back_as_arrays(tmp_path):
    s = dynshape.Scenario.builtin("hexagon").with_overrides({"disturbance.horizon_s": 0.002})
    sim = s.simulate(runs=3, seed=5, write_runs=tmp_path)
    assert sim.runs_index == tmp_path / "runs.json"
    index = json.loads(sim.runs_index.read_text())
    assert len(index["runs"]) == 3
    runs = sim.runs(as_frame=False)
    assert [r["run"] for r in runs] == [0, 1, 2]
    for r, written in zip(runs, index["runs"]):
        assert r["seed"] == written["seed"]
        t = r["time_s"]
        assert t[0] == 0.0 and t[-1] == pytest.approx(0.002)
        assert np.all(np.diff(t) > 0)
        assert all(isinstance(v, np.ndarray) and v.shape == t.shape for k, v in r.items() if k not in ("run", "seed"))
    # The same files as the command line's --write-runs.
    cli_dir = tmp_path / "cli"
    cli("simulate", "hexagon", "--set", "disturbance.horizon_s=0.002", "--runs", "3", "--seed", "5",
        "--write-runs", str(cli_dir))
    for written in index["runs"]:
        name = written["trajectory_csv"]
        assert (cli_dir / name).read_text() == (tmp_path / name).read_text()
    pd = optional("pandas")
    frames = sim.runs()
    assert isinstance(frames[0], pd.DataFrame) and frames[0].attrs["run"] == 0
    assert np.array_equal(frames[1]["time_s"].to_numpy(), runs[1]["time_s"])
    with pytest.raises(ValueError, match="write_runs"):
        s.simulate(runs=2).runs()


def test_from_dict_takes_numpy_arrays_and_scalars():
    d = dynshape.Scenario.builtin("hexagon").to_dict()
    d["grasp"]["contacts"][0]["point"] = np.asarray(d["grasp"]["contacts"][0]["point"])
    d["grasp"]["mu"] = np.float64(0.6)
    s = dynshape.Scenario.from_dict(d)
    assert s.to_dict()["grasp"]["mu"] == 0.6
    assert s.analyze().feasible


@pytest.mark.parametrize("name", dynshape.builtins())
def test_builtins_round_trip_through_a_dict_and_their_files(name, tmp_path, monkeypatch):
    s = dynshape.Scenario.builtin(name)
    c = s.analyze().condition_number
    monkeypatch.chdir(tmp_path)  # far from any data directory
    assert dynshape.Scenario.from_dict(s.to_dict()).analyze().condition_number == c
    # The data files, written out, run the same scenario from disk.
    root = dynshape.data_path(tmp_path / "data")
    path = root / f"{name}.toml"
    assert path.exists()
    from_disk = dynshape.Scenario.from_file(path)
    assert from_disk.analyze().condition_number == c
    assert from_disk.to_dict().get("builtin_files") is None
