"""dynshape from Python: analyse the hexagon grasp, draw the map of Fig. 5 (with matplotlib, when
installed), and plan a grasp of the peg.

    pip install ./python          # from the repository root
    python examples/python/hexagon_and_peg.py [output folder]
"""

import shlex
import sys
from pathlib import Path

import dynshape

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/python-example")

# The hexagon of Figs. 3-5: c of eq. (13), the singular values of N (eq. (12)).
hexagon = dynshape.Scenario.builtin("hexagon")
a = hexagon.analyze(out=out / "hexagon")
print(f"hexagon: feasible {a.feasible}, c = {a.condition_number:.4f}")
print(f"  singular values {a.singular_values}, max singular vector {a.max_singular_vector}")
print(f"  joint torques [N m] {[t.round(4).tolist() for t in a.joint_torques]}")
print(f"  friction margins [N] {a.friction_margins.round(4)}")

# Fig. 5: c and the max singular vector over the two contact heights (+-1.5 cm, 0.15 cm steps).
m = hexagon.map(progress=True)
print(f"map: {m.condition_number.shape} nodes, c from {m.condition_number.min():.3f} to {m.condition_number.max():.3f}")
try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ax = m.plot()
    ax.set_title("hexagon: c and the max singular vector (Fig. 5)")
    out.mkdir(parents=True, exist_ok=True)
    ax.figure.savefig(out / "fig5_map.png", dpi=120)
    print(f"wrote {out / 'fig5_map.png'}")
except ImportError:
    print("matplotlib is not installed: no map plot")

# Section V: plan the peg (the best 5 grasps of the grid search).
plan = dynshape.Scenario.builtin("peg").plan(top=5, progress=True)
best = plan.best
print(f"peg: best grasp c = {best.condition_number:.4f}, pose (x, y, phi) = {best.object_pose.round(4)}")
sets = " ".join("--set " + shlex.quote(f"{k}={v}") for k, v in best.overrides.items())
print(f"  analyse it: dynshape analyze peg {sets}")
print(f"  re-analysed from Python: c = {plan.scenario_of(best).analyze().condition_number:.4f}")
