"""The real-contact check (examples/python/real_contacts_mujoco.py) in its quick mode: the MuJoCo
scene is dynshape's model, the rest torques hold the grasp, and at small disturbances MuJoCo's
soft, rolling, slipping contacts reproduce dynshape's rigid runs and its predicted scatter."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from test_dynshape import optional

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "python" / "real_contacts_mujoco.py"


def load_example():
    spec = importlib.util.spec_from_file_location("real_contacts_mujoco", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses resolve their annotations through it
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    optional("mujoco")
    example = load_example()
    out = tmp_path_factory.mktemp("real-contacts")
    return example, example.main(["--quick", "--out", str(out)]), out


def grasps(summary):
    for name, entry in summary["scenarios"].items():
        for label, g in entry["grasps"].items():
            yield f"{name} {label}", g


def test_the_mujoco_scene_is_dynshapes_model(quick):
    _, summary, _ = quick
    assert set(summary["scenarios"]) == {"trifinger_peg", "peg"}
    for where, g in grasps(summary):
        check = g["mujoco_scene"]["model_check"]
        assert check["hand_mass_matrix_rel_error"] < 1e-12, where
        assert check["tip_centre_error_m"] < 1e-12, where
        assert check["task_point_error_m"] < 1e-12, where
        # The spheres touch the object at the analysed grasp (to the collision test's accuracy).
        assert abs(check["max_contact_gap_m"]) < 1e-8 and abs(check["min_contact_gap_m"]) < 1e-8, where


def test_the_rest_torques_hold_the_grasp(quick):
    _, summary, _ = quick
    for where, g in grasps(summary):
        scene, hold = g["mujoco_scene"], g["hold"]
        # Pressed in against the object held still, the contact forces are dynshape's rest forces.
        # (to 1 % of the largest: the soft friction creeps while the fingers settle)
        assert scene["settled_force_rel_error"] < 1e-2, where
        # Released, the rest torques alone hold it: no drift beyond 1 % of the smallest predicted
        # standard deviation over the horizon, no contact on its cone or broken.
        assert hold["tolerance_m"] > 0
        assert hold["drift_m"] <= hold["tolerance_m"], where
        assert hold["holds"], where
        assert hold["contacts"]["runs_on_cone"] == 0 and hold["contacts"]["runs_broken"] == 0, where


def test_at_small_disturbances_mujoco_reproduces_the_rigid_model(quick):
    _, summary, _ = quick
    for where, g in grasps(summary):
        small = g["mujoco_small"]
        # Run by run, with the same torques, MuJoCo's final task-point errors are within 5 % (RMS)
        # of dynshape's nonlinear rigid-contact runs (measured: 0.3 % to 1.1 %).
        assert small["run_by_run_difference"] < 0.05, where
        # So the scatters agree closely (same draws: no sampling error between them).
        v = small["vs_dynshape_monte_carlo"]
        assert 0.9 < v["min_axis_variance_ratio"] <= v["max_axis_variance_ratio"] < 1.1, where
        assert small["contacts"]["runs_on_cone"] == 0 and small["contacts"]["runs_broken"] == 0, where
    for name, entry in summary["scenarios"].items():
        # The nominal grasp's covariance against the linear prediction: 8 runs estimate a variance
        # to within a factor of 3 (the 99 % chi-square interval of 7 degrees of freedom is
        # [0.14, 2.9] times the true one), along each of the predicted principal axes.
        v = entry["grasps"]["nominal"]["mujoco_small"]["vs_prediction"]
        assert 1 / 3 < v["min_axis_variance_ratio"] <= v["max_axis_variance_ratio"] < 3, name


def test_large_disturbances_make_the_contacts_slip(quick):
    _, summary, _ = quick
    for where, g in grasps(summary):
        sweep = {r["scale"]: r for r in g["sweep"]}
        assert sweep[0.1]["mujoco"]["runs_on_cone"] == 0, where
        big = sweep[5.0]["mujoco"]
        assert big["runs_on_cone"] + big["runs_broken"] > 0, where
        assert big["share_of_steps_broken"] > 0, where
        assert g["slip_onset"]["mujoco_any_run"]["scale"] in (1.0, 5.0), where


def test_the_outputs_are_finite_and_written(quick):
    example, summary, out = quick
    text = (out / "summary.json").read_text()
    json.loads(text, parse_constant=lambda c: pytest.fail(f"summary.json holds {c}"))
    example.check_finite(summary)
    with pytest.raises(ValueError, match="summary.a"):
        example.check_finite({"a": math.nan})
    for where, g in grasps(summary):
        e = np.asarray(g["mujoco_paper"]["displacements_m"])
        assert e.shape == (8, 3 if where.startswith("trifinger") else 2) and np.all(np.isfinite(e)), where
    for name in summary["scenarios"]:
        for label in ("nominal", "planned"):
            assert "<mujoco" in (out / f"{name}_{label}.xml").read_text()
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return
    assert (out / "scatter.png").stat().st_size > 0


def test_a_polygon_is_cut_into_convex_pieces_of_its_area():
    example = load_example()
    peg = np.array([[-0.02, 0.0], [0.02, 0.0], [0.02, 0.06], [0.01, 0.06], [0.0, 0.08], [-0.01, 0.06], [-0.02, 0.06]])

    def area(p):
        return 0.5 * sum(p[i - 1][0] * p[i][1] - p[i][0] * p[i - 1][1] for i in range(len(p)))

    pieces = example.convex_pieces(peg)
    assert len(pieces) == 2
    assert all(example._is_convex(p) for p in pieces)
    assert sum(area(p) for p in pieces) == pytest.approx(area(peg), rel=1e-12)
    hexagon = example.regular_polygon({"sides": 6, "circumradius": 0.03})
    assert len(example.convex_pieces(hexagon)) == 1
    # An L shape: convex pieces (Hertel-Mehlhorn: at most 4 times the fewest; 2 would do), its area.
    ell = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)
    pieces = example.convex_pieces(ell)
    assert 2 <= len(pieces) <= 4 and all(example._is_convex(p) for p in pieces)
    assert sum(area(p) for p in pieces) == pytest.approx(3.0, rel=1e-12)
