"""dynshape: grasp planning by dynamics shaping for multi-fingered hands, from Python.

The Rust library runs in this process (no command-line tool is called). A :class:`Scenario` is a
scenario file's text with overrides; its methods analyse the grasp (:meth:`Scenario.analyze`),
simulate its disturbance scatter by Monte Carlo (:meth:`Scenario.simulate`), map the condition
number over two fields (:meth:`Scenario.map`, Fig. 5 of the paper) and plan a grasp
(:meth:`Scenario.plan`, Section V). Results hold numpy arrays in SI units (m, kg, s, N, rad) and
``to_dict()`` gives the JSON object of the matching ``dynshape <command> --json``.

    >>> import dynshape
    >>> a = dynshape.Scenario.builtin("hexagon").analyze()
    >>> round(a.condition_number, 2)   # doctest: +SKIP

A bad scenario raises :class:`ScenarioError` (a ``ValueError``) naming the field and the fix; an
infeasible grasp is a result with ``feasible == False``. Long calls release the GIL, stop on
Ctrl-C (``KeyboardInterrupt``) and take ``progress=``: a callable ``progress(stage, done, total)``,
or ``True`` for a tqdm bar when tqdm is installed.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._errors import ScenarioError

__all__ = [
    "Analysis",
    "Figure",
    "Grasp",
    "Map",
    "Plan",
    "Reason",
    "Scenario",
    "ScenarioError",
    "SpatialGrasp",
    "Simulation",
    "builtins",
    "__version__",
]

__version__: str = _native.version()

ProgressArg = Union[None, bool, Callable[[str, int, int], Any]]
PathLike = Union[str, "os.PathLike[str]"]


def builtins() -> List[str]:
    """The names of the built-in scenarios (``dynshape scenarios``)."""
    return list(_native.builtins())


# --- helpers -------------------------------------------------------------------------------------


def _f64(values: Any) -> np.ndarray:
    """A float64 array of ``values`` (``None`` entries become NaN)."""
    if values is None:
        return np.empty(0, dtype=np.float64)
    return np.asarray(values, dtype=np.float64)


def _opt(v: Optional[float]) -> float:
    return float("nan") if v is None else float(v)


def _toml_literal(value: Any) -> str:
    """A Python value as the TOML literal of an override (``--set path=<literal>``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, np.ndarray):
        return _toml_literal(value.tolist())
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_literal(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {_toml_literal(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"an override value must be a number, bool, string, list or dict, not {type(value).__name__}")


def _without_none(v: Any) -> Any:
    """``v`` without the ``None`` entries of its dicts (TOML has no null: an absent field)."""
    if isinstance(v, Mapping):
        return {k: _without_none(x) for k, x in v.items() if x is not None}
    if isinstance(v, (list, tuple)):
        return [_without_none(x) for x in v]
    return v


def _range_text(r: Union[str, Sequence[float]]) -> str:
    if isinstance(r, str):
        return r
    if len(r) != 3:
        raise ValueError("a range is (start, stop, step) in the field's unit, or the text 'start:stop:step'")
    return ":".join(repr(float(v)) for v in r)


class _TqdmProgress:
    """``progress=True``: a tqdm bar when tqdm is installed, otherwise nothing."""

    def __init__(self) -> None:
        try:
            from tqdm.auto import tqdm  # noqa: PLC0415 (optional dependency)
        except ImportError:
            tqdm = None
        self._tqdm = tqdm
        self._bar: Any = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if self._tqdm is None:
            return
        if self._bar is None:
            self._bar = self._tqdm(total=total, desc=stage, unit="")
        self._bar.total = total
        self._bar.n = done
        self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _run_with_progress(progress: ProgressArg, call: Callable[[Any], Any]) -> Any:
    if progress is True:
        bar = _TqdmProgress()
        try:
            return call(bar)
        finally:
            bar.close()
    if progress is None or progress is False:
        return call(None)
    if not callable(progress):
        raise TypeError("progress must be None, True (a tqdm bar) or a callable progress(stage, done, total)")
    return call(progress)


def _out(out: Optional[PathLike]) -> Optional[str]:
    return None if out is None else os.fspath(out)


# --- figures -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Figure:
    """A figure written to files: ``stem.svg``, ``stem.png`` and, for a spatial grasp, the
    interactive ``stem.html``. Shown inline in Jupyter (``_repr_svg_``, ``_repr_png_``)."""

    svg: Optional[Path]
    png: Optional[Path]
    html: Optional[Path] = None

    def _repr_svg_(self) -> Optional[str]:
        return self.svg.read_text(encoding="utf-8") if self.svg is not None else None

    def _repr_png_(self) -> Optional[bytes]:
        return self.png.read_bytes() if self.png is not None else None


def _figures(files: Optional[Sequence[str]]) -> List[Figure]:
    """The files a command wrote, grouped by stem, in the order written."""
    groups: Dict[Path, Dict[str, Path]] = {}
    for f in files or []:
        p = Path(f)
        groups.setdefault(p.with_suffix(""), {})[p.suffix.lstrip(".")] = p
    return [Figure(svg=g.get("svg"), png=g.get("png"), html=g.get("html")) for g in groups.values()]


# --- results -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Reason:
    """Why a grasp is infeasible: what (``message``), which scenario field, and the fix."""

    message: str
    field: str
    fix: str


@dataclass(frozen=True)
class Analysis:
    """One grasp's analysis (``dynshape analyze``). Arrays are float64; ``d`` is the output
    dimension (2 planar, 3 spatial, 6 for the pose output), ``k`` the number of singular values,
    ``n`` the number of contacts."""

    #: Whether the grasp can be realised (reachable, within joint limits, force closure, ...).
    feasible: bool
    #: Why not, when ``feasible`` is false.
    reasons: List[Reason]
    #: Condition number c of eq. (13) (dimensionless); ``None`` when undefined.
    condition_number: Optional[float]
    #: Singular values of the output controllability matrix N of eq. (12), descending, shape (k,).
    singular_values: np.ndarray
    #: Left singular vectors of N, one per row (output coordinates; a pose output's rotation rows
    #: are ``L dtheta``), shape (k, d).
    singular_vectors: np.ndarray
    #: Max and min singular vectors of N (unit, hand frame), shape (d,).
    max_singular_vector: np.ndarray
    min_singular_vector: np.ndarray
    #: Joint angles per finger, rad; ``None`` when the grasp cannot be realised.
    joint_angles: Optional[List[np.ndarray]]
    #: Equilibrium joint torques per finger, N m; ``None`` when not computed.
    joint_torques: Optional[List[np.ndarray]]
    #: Contact positions, hand frame, m, shape (n, 3).
    contact_positions: np.ndarray
    #: Contact forces on the object, hand frame, N, shape (n, 3); NaN where not computed.
    contact_forces: np.ndarray
    #: Normal force, tangential force magnitude and friction-cone margin per contact, N, shape (n,);
    #: NaN where not computed.
    normal_forces: np.ndarray
    tangential_forces: np.ndarray
    friction_margins: np.ndarray
    #: The object's mass, kg: as given, or computed from its density and volume.
    object_mass_kg: float
    #: Object position (m) and task point (m), hand frame.
    object_position: np.ndarray
    task_point: np.ndarray
    #: Covariance of the task point after the horizon the linear model predicts under white-noise
    #: torques held over the sample period, m^2, shape (d, d); ``None`` when not computed.
    predicted_covariance: Optional[np.ndarray]
    #: The same for one torque draw held over the whole horizon, m^2, shape (d, d).
    predicted_covariance_held: Optional[np.ndarray]
    _dict: Dict[str, Any] = field(repr=False)

    @property
    def c(self) -> Optional[float]:
        """Alias of :attr:`condition_number`."""
        return self.condition_number

    @property
    def figures(self) -> List[Figure]:
        """The figures written with ``out=`` (empty without)."""
        return _figures(self._dict.get("figures"))

    def to_dict(self) -> Dict[str, Any]:
        """The JSON object of ``dynshape analyze --json`` (a fresh copy)."""
        return json.loads(json.dumps(self._dict))

    @classmethod
    def _from_dict(cls, d: Dict[str, Any]) -> "Analysis":
        contacts = d.get("contacts", [])
        dim = 3 if not contacts else len(contacts[0]["position"])
        forces = np.full((len(contacts), dim), np.nan)
        fr = np.full((3, len(contacts)), np.nan)
        for i, c in enumerate(contacts):
            if c.get("force_n") is not None:
                forces[i] = c["force_n"]
            f = c.get("friction")
            if f is not None:
                fr[:, i] = [f["normal_force_n"], f["tangential_force_n"], f["margin_n"]]
        svs = d.get("singular_vectors", [])
        rows = [list(s["translation"]) + list(s.get("rotation") or []) for s in svs]
        vectors = np.asarray(rows, dtype=np.float64) if rows else np.empty((0, 0), dtype=np.float64)
        pred = d.get("prediction")
        cov = (lambda key: None if pred is None else _f64(pred[key]["covariance_m2"]))

        def per_finger(v: Optional[List[List[float]]]) -> Optional[List[np.ndarray]]:
            return None if v is None else [_f64(x) for x in v]

        return cls(
            feasible=bool(d["feasible"]),
            reasons=[Reason(r["message"], r["field"], r["fix"]) for r in d.get("reasons", [])],
            condition_number=d.get("condition_number"),
            singular_values=_f64(d.get("singular_values")),
            singular_vectors=vectors,
            max_singular_vector=_f64(d.get("max_singular_vector")),
            min_singular_vector=_f64(d.get("min_singular_vector")),
            joint_angles=per_finger(d.get("joint_angles")),
            joint_torques=per_finger(d.get("joint_torques")),
            contact_positions=_f64([c["position"] for c in contacts]).reshape(len(contacts), dim),
            contact_forces=forces,
            normal_forces=fr[0],
            tangential_forces=fr[1],
            friction_margins=fr[2],
            object_mass_kg=float(d["object_mass_kg"]),
            object_position=_f64(d.get("object_position")),
            task_point=_f64(d.get("task_point")),
            predicted_covariance=cov("white_noise"),
            predicted_covariance_held=cov("held"),
            _dict=d,
        )


@dataclass(frozen=True)
class Simulation:
    """A Monte Carlo simulation of eq. (7) under joint-torque disturbances (``dynshape simulate``)."""

    #: False when the grasp cannot be realised at the starting pose (then nothing was simulated and
    #: ``reason`` says why).
    feasible: bool
    reason: Optional[str]
    #: Final task-point displacement of each completed run, m (then ``L dtheta`` rows for the pose
    #: output), shape (runs completed, d).
    samples: np.ndarray
    #: Runs that reached the horizon, and those that stopped early.
    completed_runs: int
    failed_runs: int
    #: Sample mean (m, shape (d,)) and covariance (m^2, shape (d, d)); ``None`` with fewer than two
    #: completed runs.
    sample_mean: Optional[np.ndarray]
    sample_covariance: Optional[np.ndarray]
    #: Principal standard deviations of the samples, descending, m, shape (d,).
    sample_principal_std: Optional[np.ndarray]
    #: Predicted covariance of the paper's linear model, m^2, shape (d, d).
    predicted_covariance: Optional[np.ndarray]
    #: Whether the samples agree with each linear prediction (paper's stiffness, then with the
    #: internal-force stiffness) at the 95 % level.
    agrees: List[bool]
    _dict: Optional[Dict[str, Any]] = field(repr=False)

    @property
    def statistics(self) -> Dict[str, Any]:
        """The statistics of the samples and the predictions (the JSON's ``monte_carlo`` object,
        without the samples)."""
        mc = dict((self._dict or {}).get("monte_carlo", {}))
        mc.pop("displacements_m", None)
        return mc

    @property
    def figures(self) -> List[Figure]:
        """The figures written with ``out=`` (empty without)."""
        return _figures((self._dict or {}).get("figures"))

    def to_dict(self) -> Dict[str, Any]:
        """The JSON object of ``dynshape simulate --json`` (``{}`` for an infeasible grasp)."""
        return json.loads(json.dumps(self._dict or {}))

    @classmethod
    def _from_dict(cls, d: Optional[Dict[str, Any]], reason: Optional[str]) -> "Simulation":
        if d is None:
            return cls(False, reason, np.empty((0, 0)), 0, 0, None, None, None, None, [], None)
        mc = d["monte_carlo"]
        samples = _f64(mc["displacements_m"])
        if samples.ndim != 2:
            samples = samples.reshape(len(mc["displacements_m"]), -1)
        s = mc.get("sampled")
        preds = mc.get("predictions", [])
        return cls(
            feasible=True,
            reason=None,
            samples=samples,
            completed_runs=int(mc["completed_runs"]),
            failed_runs=len(mc["failed_runs"]),
            sample_mean=None if s is None else _f64(s["mean_m"]),
            sample_covariance=None if s is None else _f64(s["covariance_m2"]),
            sample_principal_std=None if s is None else _f64(s["principal_std_m"]),
            predicted_covariance=_f64(preds[0]["predicted"]["covariance_m2"]) if preds else None,
            agrees=[bool(p["agrees"]) for p in preds],
            _dict=d,
        )


@dataclass(frozen=True)
class Map:
    """The map of Fig. 5 (``dynshape map``): the analysis over a grid of two scenario fields."""

    #: The fields on the axes, and their values (the fields' units), shapes (nx,) and (ny,).
    x_field: str
    y_field: str
    x: np.ndarray
    y: np.ndarray
    #: Condition number c at each node, shape (ny, nx); NaN where undefined or infeasible.
    condition_number: np.ndarray
    #: Feasibility of each node, bool, shape (ny, nx).
    feasible: np.ndarray
    #: Max singular vector at each node, shape (ny, nx, d); NaN where not computed.
    max_singular_vector: np.ndarray
    _dict: Dict[str, Any] = field(repr=False)

    @property
    def figures(self) -> List[Figure]:
        """The figures written with ``out=`` (empty without)."""
        return _figures(self._dict.get("figures"))

    def to_dict(self) -> Dict[str, Any]:
        """The JSON object of ``dynshape map --json``."""
        return json.loads(json.dumps(self._dict))

    def plot(self, ax: Any = None) -> Any:
        """Draw the map with matplotlib (needs matplotlib): c as colour, the max singular vector
        as arrows, axes in mm; returns the axes."""
        import matplotlib.pyplot as plt  # noqa: PLC0415 (optional dependency)

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 5))
        xs, ys = np.meshgrid(self.x * 1e3, self.y * 1e3)
        mesh = ax.pcolormesh(xs, ys, self.condition_number, shading="nearest", cmap="viridis")
        ax.figure.colorbar(mesh, ax=ax, label="condition number c")
        v = self.max_singular_vector
        if v.size:
            ax.quiver(xs, ys, v[..., 0], v[..., 1], pivot="middle", headwidth=1, headlength=0, color="white")
        ax.set_xlabel(f"{self.x_field} [mm]")
        ax.set_ylabel(f"{self.y_field} [mm]")
        ax.set_aspect("equal")
        return ax

    @classmethod
    def _from_dict(cls, d: Dict[str, Any]) -> "Map":
        x, y = _f64(d["x_axis"]["values"]), _f64(d["y_axis"]["values"])
        nodes = d["nodes"]
        dim = max((len(n["max_singular_vector"]) for n in nodes), default=0)
        c = np.array([_opt(n["condition_number"]) for n in nodes], dtype=np.float64).reshape(len(y), len(x))
        ok = np.array([bool(n["feasible"]) for n in nodes], dtype=bool).reshape(len(y), len(x))
        vec = np.full((len(nodes), dim), np.nan)
        for i, n in enumerate(nodes):
            if len(n["max_singular_vector"]) == dim:
                vec[i] = n["max_singular_vector"]
        return cls(
            x_field=d["x_axis"]["field"],
            y_field=d["y_axis"]["field"],
            x=x,
            y=y,
            condition_number=c,
            feasible=ok,
            max_singular_vector=vec.reshape(len(y), len(x), dim),
            _dict=d,
        )


@dataclass(frozen=True)
class Grasp:
    """One planned grasp."""

    #: Rank among the grasps found (1 = best).
    rank: int
    #: Condition number c of eq. (13).
    condition_number: float
    #: Angle between the min singular vector and the precision axis, degrees.
    angle_deg: float
    #: Object pose (x m, y m, phi rad), shape (3,).
    object_pose: np.ndarray
    #: Contact positions, hand frame, m, shape (2, 2); and on the object, object frame, m.
    contact_positions: np.ndarray
    contact_points_object: np.ndarray
    #: Joint angles per finger, rad.
    joint_angles: List[np.ndarray]
    #: The overrides that set the scenario to this grasp (``dynshape analyze --set ...``).
    overrides: Dict[str, str]
    #: The planner's analysis of the grasp.
    analysis: Analysis

    @classmethod
    def _from_dict(cls, d: Dict[str, Any]) -> "Grasp":
        g = d.get("grasp", d)  # the grasp's fields sit beside `rank`
        pose = g["object_pose"]
        return cls(
            rank=int(d["rank"]),
            condition_number=float(g["condition_number"]),
            angle_deg=float(g["angle_deg"]),
            object_pose=_f64([pose["x"], pose["y"], pose["phi"]]),
            contact_positions=_f64([c["position"] for c in g["contacts"]]),
            contact_points_object=_f64([c["point_object"] for c in g["contacts"]]),
            joint_angles=[_f64(q) for q in g["joint_angles"]],
            overrides=dict(o.split("=", 1) for o in g["analyze_overrides"]),
            analysis=Analysis._from_dict(g["analysis"]),
        )


@dataclass(frozen=True)
class SpatialGrasp:
    """One grasp planned by the 3-D planner (a spatial scenario's ``plan``)."""

    #: Rank among the grasps found (1 = best).
    rank: int
    #: Condition number c of eq. (13), re-evaluated by the full analysis.
    condition_number: float
    #: Angle between the precision axis or plane and the smallest singular vectors, degrees.
    angle_deg: float
    #: Centre-of-mass position of the object, hand frame, m, shape (3,).
    position: np.ndarray
    #: Object orientation as roll, pitch, yaw, rad, shape (3,).
    rotation_rpy: np.ndarray
    #: The touching fingers, in contact order.
    fingers: List[str]
    #: Contact positions, hand frame, m, shape (k, 3); and on the object, object frame, m.
    contact_positions: np.ndarray
    contact_points_object: np.ndarray
    #: The overrides that set the scenario to this grasp (``dynshape analyze --set ...``).
    overrides: Dict[str, str]
    #: The planner's analysis of the grasp.
    analysis: Analysis
    #: Smallest clearance between the hand's links, the object and the palm (``None`` without the
    #: collision stage).
    clearance: Optional[Dict[str, Any]]

    @classmethod
    def _from_dict(cls, d: Dict[str, Any]) -> "SpatialGrasp":
        return cls(
            rank=int(d["rank"]),
            condition_number=float(d["condition_number"]),
            angle_deg=float(d["angle_deg"]),
            position=_f64(d["position"]),
            rotation_rpy=_f64(d["rotation_rpy"]),
            fingers=list(d["fingers"]),
            contact_positions=_f64([c["position"] for c in d["contacts"]]),
            contact_points_object=_f64([c["point_object"] for c in d["contacts"]]),
            overrides=dict(o.split("=", 1) for o in d["analyze_overrides"]),
            analysis=Analysis._from_dict(d["analysis"]),
            clearance=d.get("clearance"),
        )


def _grasp_from_dict(d: Dict[str, Any]) -> Union["Grasp", SpatialGrasp]:
    """A planar planner's grasp, or the 3-D planner's (which gives a ``position``)."""
    return SpatialGrasp._from_dict(d) if "position" in d else Grasp._from_dict(d)


@dataclass(frozen=True)
class Plan:
    """A planned grasp (``dynshape plan``): the best grasps of the grid search, best first."""

    #: The best grasps, best first (empty when no candidate survives every stage): ``Grasp`` of
    #: the planar planner, ``SpatialGrasp`` of the 3-D planner.
    top: List[Union[Grasp, SpatialGrasp]]
    #: Candidates left after each stage of the search.
    counts: Dict[str, Any]
    #: The scenario the plan ran on (to analyse a grasp: ``plan.scenario_of(plan.best)``).
    scenario: "Scenario"
    _dict: Dict[str, Any] = field(repr=False)

    @property
    def best(self) -> Optional[Union[Grasp, SpatialGrasp]]:
        """The best grasp, if any."""
        return self.top[0] if self.top else None

    @property
    def refined(self) -> Optional[Dict[str, Any]]:
        """The continuous refinement of the best grid grasps (with ``refine=``)."""
        return self._dict.get("refined")

    @property
    def figures(self) -> List[Figure]:
        """The figures written with ``out=`` (empty without)."""
        return _figures(self._dict.get("figures"))

    def scenario_of(self, grasp: Union[Grasp, SpatialGrasp]) -> "Scenario":
        """The scenario set to ``grasp`` (its object pose and contacts)."""
        return self.scenario.with_overrides(grasp.overrides)

    def to_dict(self) -> Dict[str, Any]:
        """The JSON object of ``dynshape plan --json``."""
        return json.loads(json.dumps(self._dict))


# --- scenarios -----------------------------------------------------------------------------------


class Scenario:
    """A scenario: TOML text, where it came from (files it names are read relative to it), and
    overrides of its fields. Immutable: :meth:`with_overrides` returns a new scenario."""

    __slots__ = ("_origin", "_text", "_overrides")

    def __init__(self, origin: str, text: str, overrides: Sequence[str] = ()) -> None:
        self._origin = origin
        self._text = text
        self._overrides = list(overrides)
        # Malformed TOML, a bad override or a field outside the schema raise here.
        _native.resolve(origin, text, self._overrides)

    @classmethod
    def builtin(cls, name: str) -> "Scenario":
        """A built-in scenario (see :func:`builtins`)."""
        origin, text = _native.read_source(name, True)
        return cls(origin, text)

    @classmethod
    def from_file(cls, path: PathLike) -> "Scenario":
        """A scenario TOML file; the URDF and mesh files it names are read relative to its folder."""
        origin, text = _native.read_source(os.fspath(path), False)
        return cls(origin, text)

    @classmethod
    def from_toml(cls, text: str, origin: str = "<toml>") -> "Scenario":
        """A scenario from TOML text; files it names are read relative to the folder of ``origin``
        (the current directory by default)."""
        return cls(origin, text)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], origin: str = "<dict>") -> "Scenario":
        """A scenario from a dict of its tables (as :meth:`to_dict` returns, or a TOML file read)."""
        return cls(origin, _native.json_to_toml(origin, json.dumps(_without_none(d))))

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Scenario":
        """This scenario with fields set, e.g. ``{"grasp.contacts.0.point.1": 0.015}`` (array
        elements by index; values in the field's SI unit). A string value is taken as ``--set``
        takes it: read as TOML (``"0.015"``, ``"[1, 2]"``), or as text when it does not parse
        (``"negative"``). The overrides are recorded as ``path=value``, as ``--set``."""
        extra = [f"{k}={v if isinstance(v, str) else _toml_literal(v)}" for k, v in overrides.items()]
        return Scenario(self._origin, self._text, self._overrides + extra)

    @property
    def origin(self) -> str:
        """The file path, ``built-in `name``` or the origin given."""
        return self._origin

    @property
    def toml(self) -> str:
        """The TOML text before overrides."""
        return self._text

    @property
    def overrides(self) -> List[str]:
        """The overrides, ``path=value``, in the order given."""
        return list(self._overrides)

    def to_dict(self) -> Dict[str, Any]:
        """The scenario with the overrides applied and every default filled in (the ``scenario``
        object of a result's JSON)."""
        return json.loads(_native.resolve(self._origin, self._text, self._overrides))

    def __repr__(self) -> str:
        return f"Scenario({self._origin!r}, overrides={self._overrides!r})"

    def analyze(self, out: Optional[PathLike] = None) -> Analysis:
        """Analyse the grasp (``dynshape analyze``): joint angles and torques, force closure,
        friction margins, N of eq. (12), its singular values and vectors, c of eq. (13), the
        predicted task-point covariance. With ``out``, the grasp figure and ``analysis.json`` are
        written into that folder."""
        return Analysis._from_dict(json.loads(_native.analyze(self._origin, self._text, self._overrides, _out(out))))

    def simulate(
        self,
        runs: Optional[int] = None,
        seed: Optional[int] = None,
        out: Optional[PathLike] = None,
        progress: ProgressArg = None,
    ) -> Simulation:
        """Monte Carlo simulation of eq. (7) (``dynshape simulate``): ``runs`` runs (default
        ``disturbance.runs``) from the recorded ``seed`` (default ``disturbance.seed``), each from
        rest over ``disturbance.horizon_s`` seconds. With ``out``, the grasp and scatter figures."""
        ov = list(self._overrides)
        if runs is not None:
            ov.append(f"disturbance.runs={int(runs)}")
        if seed is not None:
            ov.append(f"disturbance.seed={int(seed)}")
        text, reason = _run_with_progress(
            progress, lambda p: _native.simulate(self._origin, self._text, ov, _out(out), p)
        )
        return Simulation._from_dict(None if text is None else json.loads(text), reason)

    def map(
        self,
        x: str = "grasp.contacts.0.point.1",
        x_range: Union[str, Sequence[float]] = (-0.015, 0.015, 0.0015),
        y: str = "grasp.contacts.1.point.1",
        y_range: Union[str, Sequence[float]] = (-0.015, 0.015, 0.0015),
        out: Optional[PathLike] = None,
        progress: ProgressArg = None,
    ) -> Map:
        """The map of Fig. 5 (``dynshape map``): c and the max singular vector over the grid of the
        fields ``x`` and ``y`` (``(start, stop, step)`` in the fields' unit, m for contact heights;
        by default the contact heights over +-1.5 cm in 0.15 cm steps)."""
        xr, yr = _range_text(x_range), _range_text(y_range)
        text = _run_with_progress(
            progress,
            lambda p: _native.condition_map(self._origin, self._text, self._overrides, x, xr, y, yr, _out(out), p),
        )
        return Map._from_dict(json.loads(text))

    def plan(
        self,
        top: Optional[int] = None,
        paper_literal: bool = False,
        refine: Union[bool, int] = False,
        budget: Optional[int] = None,
        out: Optional[PathLike] = None,
        progress: ProgressArg = None,
    ) -> Plan:
        """Plan a grasp (``dynshape plan``, the paper's Section V) over the scenario's ``[plan]``
        grid (a spatial scenario: the 3-D planner over its poses, finger subsets and mesh
        contacts, its grasps ``SpatialGrasp``): the ``top`` best grasps (``plan.top_k``);
        ``paper_literal`` drops the collision checks; ``refine=True`` refines the best 3 grid grasps by a continuous local search,
        ``refine=n`` the best n, with ``budget`` evaluations per start
        (``plan.refine_evaluations``). With ``out``, the best grasp and its scatter are drawn."""
        ov = list(self._overrides)
        if budget is not None:
            ov.append(f"plan.refine_evaluations={int(budget)}")
        asked = refine is not False and refine is not None
        starts = None if isinstance(refine, bool) or refine is None else int(refine)
        text = _run_with_progress(
            progress,
            lambda p: _native.plan(
                self._origin, self._text, ov, top, bool(paper_literal), (asked, starts), _out(out), p
            ),
        )
        d = json.loads(text)
        return Plan(
            top=[_grasp_from_dict(g) for g in d["top"]],
            counts=d["counts"],
            scenario=Scenario(self._origin, self._text, d["overrides"]),
            _dict=d,
        )

