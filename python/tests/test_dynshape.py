"""The Python package against the command-line tool, on the built-ins: the same library runs behind
both, so the results must be equal to the bit (JSON numbers round-trip f64 exactly)."""

from __future__ import annotations

import _thread
import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import dynshape

REPO = Path(__file__).resolve().parents[2]


def cli_path() -> Path:
    """The `dynshape` binary: $DYNSHAPE_CLI, or the workspace's release build."""
    given = os.environ.get("DYNSHAPE_CLI")
    path = Path(given) if given else REPO / "target" / "release" / "dynshape"
    if not path.exists():
        if given:
            pytest.fail(f"DYNSHAPE_CLI={given} does not exist")
        pytest.skip("no CLI binary: build it with `cargo build --release -p dynshape-cli` or set DYNSHAPE_CLI")
    return path


def cli(*args: str, expect: int = 0) -> subprocess.CompletedProcess:
    p = subprocess.run([str(cli_path()), *args], capture_output=True, text=True)
    assert p.returncode == expect, p.stderr
    return p


def cli_json(*args: str, expect: int = 0) -> dict:
    return json.loads(cli(*args, "--json", expect=expect).stdout)


def without_times(d: dict) -> dict:
    """The result without its wall-clock fields (`elapsed_s`, the plan's `timings`, the
    refinement's `time_s`)."""
    d = dict(d)
    d.pop("elapsed_s", None)
    if "timings" in d:
        d["timings"] = {k: v for k, v in d["timings"].items() if not k.endswith("_s")}
    if d.get("refined"):
        d["refined"] = {k: v for k, v in d["refined"].items() if k != "time_s"}
    return d


def optional(module: str):
    """An optional package's module: skipped when absent, unless $DYNSHAPE_REQUIRE_OPTIONAL is
    set (as CI sets it), where its absence fails the test."""
    if os.environ.get("DYNSHAPE_REQUIRE_OPTIONAL"):
        import importlib

        return importlib.import_module(module)
    return pytest.importorskip(module)


FAST_PLAN = {"plan.contact_step": 0.002, "plan.phi_step": 0.07}


def sets(overrides: dict) -> list:
    out = []
    for k, v in overrides.items():
        out += ["--set", f"{k}={v!r}"]
    return out


# --- results equal the CLI's ---------------------------------------------------------------------


def test_builtins_are_the_clis():
    names = [line.split()[0] for line in cli("scenarios").stdout.splitlines() if line.strip()]
    assert dynshape.builtins() == names
    assert "hexagon" in names and "allegro_sugar_box" in names


@pytest.mark.parametrize("name", dynshape.builtins())
def test_analyze_equals_the_cli_on_every_builtin(name):
    a = dynshape.Scenario.builtin(name).analyze()
    feasible = a.feasible
    expected = cli_json("analyze", name, expect=0 if feasible else 3)
    assert without_times(a.to_dict()) == without_times(expected)
    assert a.to_dict()["elapsed_s"] >= 0.0


def test_overrides_equal_the_clis_set():
    s = dynshape.Scenario.builtin("hexagon").with_overrides({"grasp.contacts.0.point.1": 0.015})
    assert s.overrides == ["grasp.contacts.0.point.1=0.015"]
    a = s.analyze()
    expected = cli_json("analyze", "hexagon", "--set", "grasp.contacts.0.point.1=0.015")
    assert without_times(a.to_dict()) == without_times(expected)
    base = dynshape.Scenario.builtin("hexagon").analyze()
    assert a.condition_number != base.condition_number
    assert a.to_dict()["scenario"]["grasp"]["contacts"][0]["point"][1] == 0.015
    # Overrides compose, later ones win, and the scenario itself is unchanged.
    s2 = s.with_overrides({"grasp.contacts.0.point.1": 0.0})
    assert s2.overrides[-1] == "grasp.contacts.0.point.1=0.0"
    assert s.overrides == ["grasp.contacts.0.point.1=0.015"]
    assert s2.to_dict()["grasp"]["contacts"][0]["point"][1] == 0.0


def test_plan_equals_the_cli():
    s = dynshape.Scenario.builtin("peg").with_overrides(FAST_PLAN)
    p = s.plan(top=3)
    expected = cli_json("plan", "peg", *sets(FAST_PLAN), "--top", "3", "--quiet")
    assert without_times(p.to_dict()) == without_times(expected)
    assert len(p.top) == 3 and p.best is p.top[0]
    assert p.best.condition_number == expected["best"]["condition_number"]
    # The best grasp, analysed through its overrides, is the grasp the planner reported.
    a = p.scenario_of(p.best).analyze()
    assert a.feasible
    assert a.condition_number == pytest.approx(p.best.condition_number, rel=1e-9)


def test_plan_with_refinement_and_paper_literal_equals_the_cli():
    s = dynshape.Scenario.builtin("peg").with_overrides(FAST_PLAN)
    p = s.plan(top=2, paper_literal=True, refine=True, refine_evaluations=40)
    expected = cli_json(
        "plan", "peg", *sets(FAST_PLAN), "--set", "plan.refine_evaluations=40", "--top", "2",
        "--paper-literal", "--refine", "--quiet",
    )
    assert without_times(p.to_dict()) == without_times(expected)
    assert len(p.refined) == 2


def test_a_spatial_plan_equals_the_cli_and_its_best_grasp_reanalyses():
    # 2000 of the default space's candidates, the best two refined (the built-in refines its five).
    fast = {"plan.budget_evaluations": 2000, "plan.refine_starts": 2, "plan.refine_evaluations": 300}
    s = dynshape.Scenario.builtin("trifinger_peg").with_overrides(fast)
    p = s.plan(top=2)
    expected = cli_json("plan", "trifinger_peg", *sets(fast), "--top", "2", "--quiet")
    assert without_times(p.to_dict()) == without_times(expected)
    assert isinstance(p.best, dynshape.SpatialGrasp) and len(p.top) == 2
    assert p.top[0].condition_number == expected["best"]["condition_number"]
    assert p.top[0].position.shape == (3,) and p.top[0].contact_positions.shape == (3, 3)
    assert p.top[0].fingers == expected["best"]["fingers"]
    # Through their overrides, `analyze` gives the grasps the planner reported.
    for g in [*p.top, *p.refined]:
        a = p.scenario_of(g).analyze()
        assert a.feasible
        assert a.condition_number == pytest.approx(g.condition_number, rel=1e-9)


def test_simulate_equals_the_cli_and_gives_the_samples():
    s = dynshape.Scenario.builtin("hexagon").with_overrides({"disturbance.horizon_s": 0.002})
    sim = s.simulate(runs=12, seed=5)
    expected = cli_json("simulate", "hexagon", "--set", "disturbance.horizon_s=0.002", "--runs", "12", "--seed", "5")
    assert without_times(sim.to_dict()) == without_times(expected)
    assert sim.feasible and sim.completed_runs + sim.failed_runs == 12
    assert sim.samples.shape == (sim.completed_runs, 2) and sim.samples.dtype == np.float64
    np.testing.assert_array_equal(sim.samples, np.array(expected["monte_carlo"]["displacements_m"]))
    assert sim.sample_covariance.shape == (2, 2) and sim.predicted_covariance.shape == (2, 2)
    np.testing.assert_allclose(sim.sample_mean, sim.samples.mean(axis=0), rtol=1e-12, atol=1e-18)
    assert "displacements_m" not in sim.statistics and sim.statistics["completed_runs"] == sim.completed_runs
    # The same seed gives the same draws; another seed other draws.
    assert np.array_equal(s.simulate(runs=12, seed=5).samples, sim.samples)
    assert not np.array_equal(s.simulate(runs=12, seed=6).samples, sim.samples)


def test_map_equals_the_cli_with_its_shapes():
    s = dynshape.Scenario.builtin("hexagon")
    m = s.map(x_range=(-0.01, 0.01, 0.005), y_range=(-0.005, 0.005, 0.005))
    expected = cli_json("map", "hexagon", "--x-range", "-0.01:0.01:0.005", "--y-range", "-0.005:0.005:0.005")
    assert without_times(m.to_dict()) == without_times(expected)
    assert m.x.shape == (5,) and m.y.shape == (3,)
    assert m.condition_number.shape == (3, 5) and m.condition_number.dtype == np.float64
    assert m.feasible.shape == (3, 5) and m.feasible.dtype == np.bool_
    assert m.max_singular_vector.shape == (3, 5, 2)
    node = expected["nodes"][1 * 5 + 3]  # row-major, y outer
    assert (node["x"], node["y"]) == (m.x[3], m.y[1])
    assert m.condition_number[1, 3] == node["condition_number"]


def test_spatial_builtin_analyze_and_simulate():
    s = dynshape.Scenario.builtin("trifinger_peg")
    a = s.analyze()
    assert a.feasible
    n = len(a.to_dict()["contacts"])
    assert a.contact_positions.shape == (n, 3) and a.contact_forces.shape == (n, 3)
    assert a.predicted_covariance.shape == (3, 3)
    sim = s.with_overrides({"disturbance.horizon_s": 0.002}).simulate(runs=4, seed=1)
    assert sim.samples.shape == (sim.completed_runs, 3)


# --- arrays --------------------------------------------------------------------------------------


def test_analysis_arrays_have_the_documented_shapes_and_dtypes():
    a = dynshape.Scenario.builtin("hexagon").analyze()
    d = a.to_dict()
    k = len(d["singular_values"])
    assert a.singular_values.shape == (k,) and a.singular_values.dtype == np.float64
    assert a.singular_vectors.shape == (k, 2)
    assert a.max_singular_vector.shape == (2,) and a.min_singular_vector.shape == (2,)
    assert a.c == a.condition_number == d["condition_number"]
    assert a.condition_number == pytest.approx(a.singular_values[0] / a.singular_values[-1], rel=1e-12)
    # The singular vectors are orthonormal.
    np.testing.assert_allclose(a.singular_vectors @ a.singular_vectors.T, np.eye(k), atol=1e-12)
    assert len(a.joint_angles) == len(d["joint_angles"]) and a.joint_angles[0].dtype == np.float64
    assert [q.shape for q in a.joint_torques] == [q.shape for q in a.joint_angles]
    n = len(d["contacts"])
    for arr in (a.normal_forces, a.tangential_forces, a.friction_margins):
        assert arr.shape == (n,) and arr.dtype == np.float64
    assert a.friction_margins[0] == d["contacts"][0]["friction"]["margin_n"]
    assert a.predicted_covariance.shape == (2, 2)
    np.testing.assert_array_equal(a.predicted_covariance, a.predicted_covariance.T)
    assert a.reasons == []


def test_an_infeasible_grasp_is_a_result_not_an_exception():
    s = dynshape.Scenario.builtin("hexagon").with_overrides({"object.pose.position": [0.0, 0.5]})
    a = s.analyze()
    assert a.feasible is False and a.reasons and a.condition_number is None
    assert a.reasons[0].field and a.reasons[0].fix
    assert a.singular_values.shape == (0,)
    expected = cli_json("analyze", "hexagon", "--set", "object.pose.position=[0.0, 0.5]", expect=3)
    assert without_times(a.to_dict()) == without_times(expected)
    sim = s.simulate(runs=2)
    assert sim.feasible is False and "out of reach" in sim.reason and sim.samples.size == 0


# --- scenarios -----------------------------------------------------------------------------------


def test_a_scenario_from_a_file_text_or_dict_analyses_as_the_builtin(tmp_path):
    text = cli("scenarios", "--show", "hexagon").stdout
    base = dynshape.Scenario.builtin("hexagon").analyze()
    path = tmp_path / "hexagon.toml"
    path.write_text(text)
    from_file = dynshape.Scenario.from_file(path)
    assert from_file.origin == str(path)
    for s in (from_file, dynshape.Scenario.from_toml(text), dynshape.Scenario.from_dict(from_file.to_dict())):
        a = s.analyze()
        assert a.condition_number == base.condition_number
        np.testing.assert_array_equal(a.singular_values, base.singular_values)
    d = dynshape.Scenario.builtin("hexagon").to_dict()
    assert d["name"] == "hexagon" or "hand" in d


# --- errors --------------------------------------------------------------------------------------


def raises_scenario_error(call) -> dynshape.ScenarioError:
    with pytest.raises(dynshape.ScenarioError) as info:
        call()
    assert isinstance(info.value, ValueError)
    return info.value


def test_errors_name_the_field_and_the_fix_exactly_as_the_cli():
    cases = [
        (lambda: dynshape.Scenario.builtin("hexagon").with_overrides({"grasp.contacts.7.point.1": 0.0}),
         ["analyze", "hexagon", "--set", "grasp.contacts.7.point.1=0.0"], "grasp.contacts"),
        (lambda: dynshape.Scenario.builtin("hexagon").with_overrides({"grasp.contactz": 1}),
         ["analyze", "hexagon", "--set", "grasp.contactz=1"], "grasp"),
        (lambda: dynshape.Scenario.builtin("hexagon").with_overrides({"disturbance.runs": 0}).simulate(),
         ["simulate", "hexagon", "--set", "disturbance.runs=0"], ""),
        (lambda: dynshape.Scenario.builtin("hexagon").with_overrides({"hand.fingers.0.links.0.length": -1.0}).analyze(),
         ["analyze", "hexagon", "--set", "hand.fingers.0.links.0.length=-1.0"], "hand.fingers"),
        (lambda: dynshape.Scenario.builtin("peg").plan(top=2, refine=5),
         ["plan", "peg", "--top", "2", "--refine=5", "--quiet"], "plan.refine_starts"),
    ]
    for call, args, field in cases:
        e = raises_scenario_error(call)
        p = cli(*args, expect=2)
        assert p.stderr.strip() == f"error: {e}", args
        assert e.field.startswith(field), (e.field, field)
        assert e.origin == "built-in `hexagon`" or e.origin.startswith("built-in `")
        if field:
            assert f"field `{e.field}`" in str(e) and e.fix and e.fix in str(e)


def test_every_other_bad_input_raises_the_documented_exception(tmp_path):
    e = raises_scenario_error(lambda: dynshape.Scenario.builtin("no_such"))
    assert "hexagon" in e.fix
    e = raises_scenario_error(lambda: dynshape.Scenario.from_file(tmp_path / "missing.toml"))
    assert e.origin == str(tmp_path / "missing.toml")
    e = raises_scenario_error(lambda: dynshape.Scenario.from_toml("[hand\nx = 1"))
    assert "malformed TOML" in e.problem and e.fix
    e = raises_scenario_error(lambda: dynshape.Scenario.from_dict({"hand": 1}))
    e = raises_scenario_error(lambda: dynshape.Scenario.builtin("hexagon").map(x_range=(0.0, 0.01, -1.0)))
    assert e.field == "x_range" and e.fix
    with pytest.raises(TypeError):
        dynshape.Scenario.builtin("hexagon").with_overrides({"grasp.contacts.0.point.1": object()})
    with pytest.raises(TypeError):
        dynshape.Scenario.builtin("hexagon").simulate(runs=2, progress="yes")


# --- progress and interruption -------------------------------------------------------------------


def test_progress_reaches_the_callback_on_the_calling_thread():
    seen = []
    caller = threading.get_ident()

    def progress(stage, done, total):
        assert threading.get_ident() == caller
        seen.append((stage, done, total))

    s = dynshape.Scenario.builtin("hexagon").with_overrides({"disturbance.horizon_s": 0.05})
    sim = s.simulate(runs=20, progress=progress)
    assert sim.completed_runs == 20
    assert seen and seen[-1] == ("Monte Carlo", 20, 20)
    assert all(b[1] >= a[1] for a, b in zip(seen, seen[1:]))


@pytest.mark.parametrize("name", ["peg", "trifinger_peg"])
def test_a_plans_progress_counts_the_search_then_the_refinement_to_its_end(name):
    seen = []

    def progress(stage, done, total):
        seen.append((stage, done, total))

    s = dynshape.Scenario.builtin(name)
    s.plan(refine=2, refine_evaluations=40, budget=2000 if name == "trifinger_peg" else None, progress=progress)
    stages = [stage for stage, _, _ in seen]
    assert stages[0] == "planning" and stages[-1] == "refinement", stages
    # The search's updates all come before the refinement's, which end at 2 starts x 40 trials.
    assert stages.index("refinement") > max(i for i, st in enumerate(stages) if st == "planning")
    assert seen[-1] == ("refinement", 80, 80)
    assert dynshape.PROGRESS_UNITS["refinement"] == "trial points"


@pytest.fixture
def ctrl_c_raises():
    """Python's own SIGINT handler for the test: a process started in the background by a
    non-interactive shell begins with SIGINT ignored, and Python then installs no handler, so
    a Ctrl-C (and `_thread.interrupt_main`) would raise nothing."""
    saved = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, saved)


def test_a_long_plan_is_interrupted_by_ctrl_c(ctrl_c_raises):
    s = dynshape.Scenario.builtin("peg").with_overrides({"plan.contact_step": 0.0005, "plan.phi_step": 0.005})
    seen = []

    def progress(stage, done, total):
        if not seen:
            # Ctrl-C, as the terminal delivers it: a SIGINT seen by the main thread.
            threading.Timer(0.2, _thread.interrupt_main).start()
        seen.append((done, total))

    with pytest.raises(KeyboardInterrupt):
        s.plan(progress=progress)
    done, total = seen[-1]
    assert done < total, f"the plan ran to the end ({done}/{total}) instead of stopping"


def test_an_exception_in_the_callback_cancels_and_propagates(ctrl_c_raises):
    class Stop(Exception):
        pass

    def progress(stage, done, total):
        raise Stop()

    with pytest.raises(Stop):
        dynshape._native._sleep_steps(30.0, progress)
    with pytest.raises(KeyboardInterrupt):
        threading.Timer(0.2, _thread.interrupt_main).start()
        dynshape._native._sleep_steps(30.0, None)
    assert dynshape._native._sleep_steps(0.05, None) == 5


def test_the_package_imports_and_runs_without_matplotlib_or_tqdm():
    code = (
        "import sys; sys.modules['matplotlib'] = None; sys.modules['tqdm'] = None\n"
        "import dynshape\n"
        "s = dynshape.Scenario.builtin('hexagon').with_overrides({'disturbance.horizon_s': 0.002})\n"
        "print(s.simulate(runs=3, progress=True).completed_runs)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "3"


# --- figures -------------------------------------------------------------------------------------


def test_figures_are_written_and_shown_in_jupyter(tmp_path):
    a = dynshape.Scenario.builtin("hexagon").analyze(out=tmp_path)
    assert (tmp_path / "analysis.json").exists()
    (fig,) = a.figures
    assert fig.svg == tmp_path / "grasp.svg" and fig.png == tmp_path / "grasp.png"
    svg = fig._repr_svg_()
    root = svg[svg.index("<svg"):svg.index(">", svg.index("<svg"))]
    # Scaled to the cell: a viewBox, a relative width, no fixed height; one format embedded.
    assert 'viewBox="0 0 ' in root and 'width="100%"' in root and " height=" not in root, root
    assert "max-width:" in root
    assert fig._repr_png_() is None and fig.png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert svg[len(svg) - 200:] == fig.svg.read_text()[-200:]
    with pytest.raises(ValueError, match="interactive"):
        fig.interactive()
    # A spatial grasp's interactive view, inline.
    (fig3,) = dynshape.Scenario.builtin("three_finger_prism").analyze(out=tmp_path / "prism").figures
    page = fig3.interactive()._repr_html_()
    assert page.startswith("<iframe srcdoc=") and "&lt;" in page
    on_disk = json.loads((tmp_path / "analysis.json").read_text())
    assert without_times(on_disk) == without_times(a.to_dict())


# --- typing and documentation --------------------------------------------------------------------


def test_the_stubs_cover_the_extension_and_every_public_call_is_documented():
    import ast
    import inspect

    stub = Path(dynshape.__file__).with_name("_native.pyi")
    assert Path(dynshape.__file__).with_name("py.typed").exists()
    declared = {n.name for n in ast.parse(stub.read_text()).body if isinstance(n, ast.FunctionDef)}
    exported = {n for n in dir(dynshape._native) if not n.startswith("__") and callable(getattr(dynshape._native, n))}
    assert exported == declared
    for name in dynshape.__all__:
        obj = getattr(dynshape, name)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            assert inspect.getdoc(obj), name
    for name, member in inspect.getmembers(dynshape.Scenario):
        if not name.startswith("_"):
            assert inspect.getdoc(member), f"Scenario.{name}"
            sig = getattr(member, "__func__", member)
            if inspect.isfunction(sig):
                assert "return" in sig.__annotations__, f"Scenario.{name} has no return annotation"


# --- the example notebook ------------------------------------------------------------------------


def test_the_example_notebook_runs_headless(tmp_path):
    nbformat = optional("nbformat")
    nbclient = optional("nbclient")
    optional("ipykernel")
    nb = nbformat.read(REPO / "examples" / "python" / "quickstart.ipynb", as_version=4)
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    svgs = [o for o in outputs if "image/svg+xml" in o.get("data", {})]
    assert len(svgs) == 2 and not [o for o in outputs if "image/png" in o.get("data", {})]
    assert any("text/html" in o.get("data", {}) and "<iframe" in o["data"]["text/html"] for o in outputs)
    assert (tmp_path / "out" / "notebook" / "peg").is_dir()
