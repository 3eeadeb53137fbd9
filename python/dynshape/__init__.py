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

import dataclasses
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _models, _native
from ._errors import ScenarioError
from ._models import urdf_from_mujoco, urdf_from_pinocchio

__all__ = [
    "Analysis",
    "Figure",
    "Grasp",
    "Map",
    "Matrices",
    "Plan",
    "Reason",
    "RefinedGrasp",
    "Robustness",
    "Scenario",
    "ScenarioError",
    "SpatialGrasp",
    "Simulation",
    "builtins",
    "data_path",
    "export_builtin",
    "urdf_from_mujoco",
    "urdf_from_pinocchio",
    "__version__",
]

__version__: str = _native.version()

ProgressArg = Union[None, bool, Callable[[str, int, int], Any]]
PathLike = Union[str, "os.PathLike[str]"]


def builtins() -> List[str]:
    """The names of the built-in scenarios (``dynshape scenarios``)."""
    return list(_native.builtins())


def export_builtin(name: str, directory: PathLike) -> Path:
    """Write the built-in scenario ``name`` into ``directory`` as ``<name>.toml`` with the data
    files it names (URDF, MJCF, meshes) at the same relative paths and their licences
    (``dynshape scenarios --export NAME DIR``); returns the scenario file, which
    :meth:`Scenario.from_file` reads and a copy of which can be edited."""
    scenario, _files = _native.export_builtin(name, os.fspath(directory))
    return Path(scenario)


def data_path(directory: Optional[PathLike] = None) -> Path:
    """A folder holding every built-in scenario and its data files (URDFs, MJCF, meshes, with
    their licences), written on first use: ``directory``, by default ``dynshape-<version>`` in
    the user's cache folder (``$XDG_CACHE_HOME`` or ``~/.cache``). The built-ins themselves read
    the copies compiled into the library; these files are for reading, editing and other tools."""
    if directory is None:
        cache = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        directory = os.path.join(cache, f"dynshape-{__version__}")
    root = Path(directory)
    for name in builtins():
        if not (root / f"{name}.toml").exists():
            export_builtin(name, root)
    return root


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
    """``v`` as plain JSON values (numpy arrays and scalars, tuples and paths converted) without
    the ``None`` entries of its dicts (TOML has no null: an absent field)."""
    if isinstance(v, Mapping):
        return {str(k): _without_none(x) for k, x in v.items() if x is not None}
    if isinstance(v, np.ndarray):
        return _without_none(v.tolist())
    if isinstance(v, (list, tuple)):
        return [_without_none(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, os.PathLike):
        return os.fspath(v)
    return v


#: How deeply an override's value or a scenario dict may nest (a scenario's tables nest 5 deep).
MAX_DEPTH = 32


def _check_depth(value: Any, where: str) -> None:
    """Refuse a value nested deeper than :data:`MAX_DEPTH` (without recursion)."""
    stack = [(value, 1)]
    while stack:
        v, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise ScenarioError(
                f"{where}: nested more than {MAX_DEPTH} levels deep\n  fix: a scenario's fields nest at most a few "
                "levels (tables of arrays of tables): give the value of one field",
                "", where, f"nested more than {MAX_DEPTH} levels deep", "give the value of one field",
            )
        if isinstance(v, Mapping):
            stack.extend((x, depth + 1) for x in v.values())
        elif isinstance(v, (list, tuple)):
            stack.extend((x, depth + 1) for x in v)


def _written_field(reached: str, written: Sequence[str]) -> Optional[str]:
    """The field of ``written`` that the library's error field ``reached`` comes from: the same,
    a prefix of it (``grasp.contacts`` for ``grasp.contacts.0.mu``), or one with the same last
    name that fills it as a default (``grasp.mu`` for ``grasp.contacts.0.mu``); ``None`` when
    none does."""
    if not reached:
        return None
    for w in reversed(list(written)):
        if w == reached or reached.startswith(w + "."):
            return w
    last = reached.rsplit(".", 1)[-1]
    for w in reversed(list(written)):
        if w.rsplit(".", 1)[-1] == last and w.split(".", 1)[0] == reached.split(".", 1)[0]:
            return w
    return None



def _mesh_arrays(shape: Any) -> Optional[Tuple[np.ndarray, np.ndarray, Dict[str, Any]]]:
    """``(vertices, faces, other fields)`` of an in-memory mesh shape, ``None`` for any other."""
    if isinstance(shape, Mapping):
        if shape.get("kind") == "mesh" and "vertices" in shape and "faces" in shape:
            rest = {k: v for k, v in shape.items() if k not in ("kind", "vertices", "faces", "file")}
            return np.asarray(shape["vertices"], dtype=np.float64), np.asarray(shape["faces"]), rest
        return None
    if hasattr(shape, "vertices") and hasattr(shape, "faces"):
        return np.asarray(shape.vertices, dtype=np.float64), np.asarray(shape.faces), {}
    return None


def _holds_models(d: Mapping[str, Any]) -> bool:
    hand, obj = d.get("hand"), d.get("object")
    urdf = hand.get("urdf") if isinstance(hand, Mapping) else None
    if _models.is_pinocchio_model(urdf) or _models.is_mujoco_model(urdf):
        return True
    shape = obj.get("shape") if isinstance(obj, Mapping) else None
    return (isinstance(urdf, str) and urdf.lstrip().startswith("<")) or _mesh_arrays(shape) is not None


def _holds_files(d: Mapping[str, Any], directory: PathLike) -> bool:
    """Whether ``d`` names a file written by :func:`_models_written` into ``directory``."""
    names = [d.get("hand", {}).get("urdf"), d.get("object", {}).get("shape", {}).get("file")]
    return any(isinstance(n, str) and (Path(directory) / n).exists() for n in names)


def _models_written(d: Mapping[str, Any], directory: Optional[PathLike]) -> Dict[str, Any]:
    """``d`` with its in-memory URDF text and mesh arrays written as files into ``directory``
    and named by their file names there."""
    import hashlib  # noqa: PLC0415

    if directory is None:
        raise ScenarioError(
            "(scenario dict): a URDF text or a mesh given as arrays is written as a file, so that the "
            "scenario reruns from disk\n  fix: give from_dict(..., directory=DIR), a folder to write them into",
            "<dict>", "", "a URDF text or a mesh given as arrays needs a directory", "give directory=DIR",
        )
    root = Path(directory)
    root.mkdir(parents=True, exist_ok=True)
    hand = d.get("hand")
    if isinstance(hand, Mapping) and _models.is_pinocchio_model(hand.get("urdf")):
        d = {**d, "hand": {**hand, "urdf": _models.urdf_from_pinocchio(hand["urdf"])}}
    elif isinstance(hand, Mapping) and _models.is_mujoco_model(hand.get("urdf")):
        d = {**d, "hand": {**hand, "urdf": _models.urdf_from_mujoco(hand["urdf"])}}
    out = json.loads(json.dumps(_without_none({k: v for k, v in d.items() if k != "object"})))
    obj = dict(d.get("object") or {})

    def write(stem: str, ext: str, text: str) -> str:
        name = f"{stem}-{hashlib.sha256(text.encode()).hexdigest()[:12]}.{ext}"
        tmp = root / f".{name}.tmp-{os.getpid()}"
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, root / name)
        return name

    urdf = out.get("hand", {}).get("urdf")
    if isinstance(urdf, str) and urdf.lstrip().startswith("<"):
        out["hand"]["urdf"] = write("hand", "urdf", urdf)
    mesh = _mesh_arrays(obj.get("shape"))
    if mesh is not None:
        v, f, rest = mesh
        if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
            raise ScenarioError(
                f"(scenario dict): field `object.shape.vertices`: a mesh's vertices are an (n, 3) array of finite "
                f"numbers (m), not shape {v.shape}\n  fix: give the vertices as rows x, y, z",
                "<dict>", "object.shape.vertices", "not an (n, 3) array of finite numbers", "rows x, y, z",
            )
        if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer) or f.size == 0 \
                or f.min() < 0 or f.max() >= len(v):
            raise ScenarioError(
                f"(scenario dict): field `object.shape.faces`: a mesh's faces are a (k, 3) integer array of vertex "
                f"indices in [0, {len(v)})\n  fix: give triangles as rows of three indices from 0",
                "<dict>", "object.shape.faces", "not a (k, 3) array of vertex indices", "rows of three indices from 0",
            )
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in v.tolist()]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f.tolist()]
        obj["shape"] = {"kind": "mesh", "file": write("object", "obj", "\n".join(lines) + "\n"), **rest}
    out["object"] = json.loads(json.dumps(_without_none(obj)))
    return out



def _range_text(r: Union[str, Sequence[float]]) -> str:
    if isinstance(r, str):
        return r
    if len(r) != 3:
        raise ValueError("a range is (start, stop, step) in the field's unit, or the text 'start:stop:step'")
    return ":".join(repr(float(v)) for v in r)


#: What a progress callback's ``done`` and ``total`` count, per stage.
PROGRESS_UNITS = {
    "planning": "poses",
    "refinement": "trial points",
    "Monte Carlo": "runs",
    "map": "nodes",
    "write runs": "runs",
    "robustness": "draws",
    "robust ranking": "draws",
}


class _TqdmProgress:
    """``progress=True``: a tqdm bar per stage (its unit from :data:`PROGRESS_UNITS`) when tqdm
    is installed, otherwise nothing."""

    def __init__(self) -> None:
        self._stage = ""
        try:
            from tqdm.auto import tqdm  # noqa: PLC0415 (optional dependency)
        except ImportError:
            tqdm = None
        self._tqdm = tqdm
        self._bar: Any = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if self._tqdm is None:
            return
        if self._bar is not None and self._stage != stage:
            self._bar.close()
            self._bar = None
        if self._bar is None:
            self._stage = stage
            self._bar = self._tqdm(total=total, desc=stage, unit=" " + PROGRESS_UNITS.get(stage, "steps"))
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



def _rotation_matrix(rotation: Sequence[float]) -> np.ndarray:
    """The 3x3 rotation matrix of a result's ``object_rotation``: the row-major 9-list of a spatial
    analysis, or the planar angle ``[phi]`` (rad, about the hand's z axis)."""
    r = _f64(rotation)
    if r.size == 9:
        return r.reshape(3, 3)
    if r.size == 1:
        c, s = math.cos(r[0]), math.sin(r[0])
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    raise ValueError(f"an object rotation is 9 numbers (row-major 3x3) or 1 (planar phi), not {r.size}")


def _quaternion_wxyz(m: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z), w >= 0, of the rotation matrix ``m`` (Shepperd's method)."""
    t = np.trace(m)
    if t > 0:
        w = math.sqrt(1.0 + t) / 2
        q = np.array([w, (m[2, 1] - m[1, 2]) / (4 * w), (m[0, 2] - m[2, 0]) / (4 * w), (m[1, 0] - m[0, 1]) / (4 * w)])
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        r = math.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 0.0))
        q = np.empty(4)
        q[1 + i] = r / 2
        q[0] = (m[k, j] - m[j, k]) / (2 * r)
        q[1 + j] = (m[j, i] + m[i, j]) / (2 * r)
        q[1 + k] = (m[k, i] + m[i, k]) / (2 * r)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def _singular_value_units(convention: Mapping[str, Any], stiffness_is_zero: bool) -> str:
    """The units of N's singular values under an analysis' ``n_convention`` (eq. (12))."""
    base = "m s^-2 per N m (task-point acceleration per joint torque; a pose output's rotation rows are L dtheta, m)"
    kind = convention.get("kind")
    if kind == "acceleration" or stiffness_is_zero:
        return base + ": N is its first block P B_x alone" + ("" if kind == "acceleration" else " (K = 0)")
    if kind == "time_scaled":
        t = convention.get("time_unit_s")
        return base + f"; block k of N multiplied by ({t!r} s)^(2k): eq. (12) with time in units of {t!r} s (c depends on the time unit)"
    return base + "; block k of N carries s^-2k more: eq. (12) in seconds (c depends on the time unit)"

def _read_csv(path: Path) -> Tuple[List[str], np.ndarray]:
    """A CSV written by the library: ``#`` comment lines, a header, then numbers."""
    lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln and not ln.startswith("#")]
    names = lines[0].split(",")
    rows = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]], dtype=np.float64).reshape(-1, len(names))
    return names, rows


# --- figures -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Figure:
    """A figure written to files: ``stem.svg``, ``stem.png`` and, for a spatial grasp, the
    interactive ``stem.html``. Jupyter shows one format inline, the SVG, scaled to the cell's
    width (its ``viewBox`` kept, ``width="100%"``, at most its drawn size); the PNG is on disk for
    other uses, and :meth:`interactive` shows the 3-D scene inline."""

    svg: Optional[Path]
    png: Optional[Path]
    html: Optional[Path] = None

    def svg_text(self, width: str = "100%") -> Optional[str]:
        """The SVG, its root sized to ``width`` (any CSS width) with its aspect kept by its
        ``viewBox``, at most its drawn width."""
        if self.svg is None:
            return None
        return _scalable_svg(self.svg.read_text(encoding="utf-8"), width)

    def _repr_svg_(self) -> Optional[str]:
        return self.svg_text()

    def _repr_png_(self) -> Optional[bytes]:
        # Only without an SVG, so that a notebook embeds one format.
        return self.png.read_bytes() if self.svg is None and self.png is not None else None

    def interactive(self, height_px: int = 600) -> "_Html":
        """The interactive 3-D view (``stem.html``, a spatial grasp's) for inline display in
        Jupyter: an ``iframe`` holding the page; raises ``ValueError`` for a figure without one."""
        if self.html is None:
            raise ValueError("this figure has no interactive view (only spatial grasps have one)")
        return _Html(self.html.read_text(encoding="utf-8"), int(height_px))


@dataclass(frozen=True)
class _Html:
    """A standalone HTML page shown inline in Jupyter, in an ``iframe``."""

    page: str
    height_px: int

    def _repr_html_(self) -> str:
        import html as _html  # noqa: PLC0415

        return (
            f'<iframe srcdoc="{_html.escape(self.page, quote=True)}" style="width:100%;'
            f'height:{self.height_px}px;border:0"></iframe>'
        )


def _scalable_svg(text: str, width: str) -> str:
    """``text`` with its root ``<svg>`` sized to ``width`` and the height following the
    ``viewBox`` (added from the drawn size when absent)."""
    import re  # noqa: PLC0415

    m = re.search(r"<svg\b[^>]*>", text)
    if m is None:
        return text
    tag = m.group(0)
    attr = lambda name: re.search(rf'\s{name}="([^"]*)"', tag)  # noqa: E731
    w, h = attr("width"), attr("height")
    drawn_w = re.sub(r"[^0-9.]", "", w.group(1)) if w else ""
    drawn_h = re.sub(r"[^0-9.]", "", h.group(1)) if h else ""
    new = re.sub(r'\s(width|height|style)="[^"]*"', "", tag)
    if attr("viewBox") is None and drawn_w and drawn_h:
        new = new.replace("<svg", f'<svg viewBox="0 0 {drawn_w} {drawn_h}"', 1)
    style = f"max-width:{drawn_w}px;height:auto" if drawn_w else "height:auto"
    new = new.replace("<svg", f'<svg width="{width}" style="{style}"', 1)
    return text[: m.start()] + new + text[m.end():]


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
    #: Contact positions, hand frame, m, shape (n, d) (d = 2 planar, 3 spatial).
    contact_positions: np.ndarray
    #: Contact forces on the object, hand frame, N, shape (n, d); NaN where not computed.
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
    #: The hand's joints in the order of :attr:`q` (fingers in the scenario's order, each from its
    #: base to its tip); empty when the grasp cannot be placed.
    joint_names: List[str]
    #: Every joint angle in the order of :attr:`joint_names`, rad, shape (n_q,); empty when the
    #: grasp cannot be placed.
    q: np.ndarray
    #: The hand's joint-space mass matrix M_H of eq. (3) at ``q`` (block diagonal, one block per
    #: finger), kg m^2, shape (n_q, n_q); ``None`` when the grasp cannot be placed.
    hand_mass_matrix: Optional[np.ndarray]
    #: Per finger, the Jacobian of its contact point (hand frame, m/rad), shape (3, joints of the
    #: finger): ``v = J_i qdot_i``; ``None`` when the grasp cannot be placed.
    contact_jacobians: Optional[List[np.ndarray]]
    #: The object's orientation in the hand frame as a rotation matrix, shape (3, 3) (a planar
    #: grasp: the rotation by phi about z).
    object_rotation: np.ndarray
    #: The same as a unit quaternion (w, x, y, z), w >= 0, shape (4,).
    object_quaternion: np.ndarray
    #: The units of :attr:`singular_values` (they depend on ``to_dict()["n_convention"]``).
    singular_value_units: str
    _dict: Dict[str, Any] = field(repr=False)
    #: The scenario analysed, for the matrices (computed on first use).
    _scenario: Optional["Scenario"] = field(default=None, repr=False, compare=False)
    _cache: Dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    # --- the linear model and the matrices of eqs. (1)-(12), computed by the library on first use

    @property
    def matrices(self) -> "Matrices":
        """The matrices behind this analysis (:class:`Matrices`), from the library (computed on
        first use by building the scenario again)."""
        if "matrices" not in self._cache:
            if self._scenario is None:
                raise ValueError("this analysis carries no scenario: use Scenario.analyze() or Plan.scenario_of(grasp)")
            self._cache["matrices"] = self._scenario.matrices()
        return self._cache["matrices"]

    @property
    def output_controllability(self) -> np.ndarray:
        """N of eq. (12) without its zero blocks, shape (d, blocks * n_q): ``[C A B, C A^3 B, ...]``,
        block k = ``P (-K)^k B_x`` (times the convention's time scale); units in
        :attr:`singular_value_units`. ``singular_values`` are its singular values."""
        return self.matrices.output_controllability

    N = output_controllability

    @property
    def output_controllability_blocks(self) -> List[np.ndarray]:
        """The blocks of :attr:`output_controllability`, each shape (d, n_q)."""
        return self.matrices.output_controllability_blocks

    @property
    def A(self) -> np.ndarray:
        """A of eq. (9) in the reduced state ``[dx_O; dxdot_O]``: ``[[0, I], [-K, 0]]``."""
        return self.matrices.A

    @property
    def B(self) -> np.ndarray:
        """B of eq. (9) in the reduced state: ``[0; B_x]``, B_x the object rows of M_sys^-1."""
        return self.matrices.B

    @property
    def C(self) -> np.ndarray:
        """C of eq. (10) in the reduced state: ``[P, 0]``, P = dp/dx_O."""
        return self.matrices.C

    @property
    def stiffness(self) -> np.ndarray:
        """K = B_x G of the linear model, ``ddx_O = -K dx_O + B_x dtau``, 1/s^2 (per m or rad)."""
        return self.matrices.stiffness

    @property
    def grasp_matrix(self) -> np.ndarray:
        """The grasp matrix W of eq. (1), restricted (m x d n): wrench on the object per contact force."""
        return self.matrices.grasp_matrix

    @property
    def internal_force_basis(self) -> np.ndarray:
        """The internal-force basis E of eq. (5), W E = 0, shape (d n, n_I), N per N."""
        return self.matrices.internal_force_basis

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
    def _from_dict(cls, d: Dict[str, Any], scenario: Optional["Scenario"] = None) -> "Analysis":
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

        fingers = d.get("fingers") or []
        rotation = _rotation_matrix(d.get("object_rotation") or [0.0])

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
            joint_names=[n for f in fingers for n in f["joint_names"]],
            q=_f64([x for f in fingers for x in f["joint_angles"]]),
            hand_mass_matrix=None if d.get("hand_mass_matrix") is None else _f64(d["hand_mass_matrix"]),
            contact_jacobians=None if d.get("fingers") is None else [_f64(f["contact_jacobian"]) for f in fingers],
            object_rotation=rotation,
            object_quaternion=_quaternion_wxyz(rotation),
            singular_value_units=_singular_value_units(d.get("n_convention") or {}, bool(d.get("stiffness_is_zero"))),
            _dict=d,
            _scenario=scenario,
        )


@dataclass(frozen=True)
class Matrices:
    """The matrices the library builds to analyse a grasp (:meth:`Scenario.matrices`), float64, SI
    units, hand frame, in the restricted coordinates of the analysis: m = 3 (planar ``x, y, phi``)
    or 6 (spatial ``[dp; dtheta]``) object coordinates, d = output rows, n contacts, n_q joints.
    With redundant fingers the object coordinates are followed by the fingers' self-motion
    coordinates in ``A``, ``B``, ``K``, ``B_x`` and ``G``."""

    #: N of eq. (12) without its zero blocks: ``[C A B, C A^3 B, ...]``, shape (d, blocks * n_q).
    output_controllability: np.ndarray
    #: How many blocks N holds (1 when K = 0 or under the acceleration convention).
    blocks: int
    #: The convention of N (``{"kind": "paper_si"}``, ``{"kind": "time_scaled", "time_unit_s": t}``
    #: or ``{"kind": "acceleration"}``): block k is scaled by ``t^(2k)`` under ``time_scaled``.
    convention: Dict[str, Any]
    #: Whether K = 0 (then every convention gives the same N).
    stiffness_is_zero: bool
    #: ``"paper"`` (K = B_x G) or ``"with_internal_force"``.
    stiffness_model: str
    #: Singular values of N, descending (the analysis' ``singular_values``).
    singular_values: np.ndarray
    #: The reduced linear model of eqs. (9)-(10), state ``[dx_O; dxdot_O]``: ``A = [[0, I], [-K, 0]]``
    #: (1/s^2 and 1), ``B = [0; B_x]`` (1/(kg m^2) or 1/(kg m)), ``C = [P, 0]`` (m per m or rad).
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    #: ``P = dp/dx_O`` (d x m): the output per object displacement.
    output_map: np.ndarray
    #: ``B_x``: the object rows of M_sys^-1 (m x n_q), object acceleration per joint torque.
    input_map: np.ndarray
    #: ``K`` (m x m), 1/s^2: ``ddx_O = -K dx_O + B_x dtau``.
    stiffness: np.ndarray
    #: ``G = d g_sys / d x_O`` (n_q x m), N m per m or rad (zero without gravity).
    gravity_stiffness: np.ndarray
    #: ``M_sys`` of eq. (7) (n_q x n_q) and its inverse.
    mass_system: np.ndarray
    mass_system_inverse: np.ndarray
    #: ``M_H`` of eq. (3), kg m^2 (n_q x n_q), and ``M_O`` of eq. (4), kg and kg m^2 (m x m).
    hand_mass_matrix: np.ndarray
    object_mass_matrix: np.ndarray
    #: The block-diagonal contact Jacobian J of eq. (1), restricted (d n x n_q), m/rad.
    jacobian: np.ndarray
    #: The grasp matrix W of eq. (1), restricted (m x d n).
    grasp_matrix: np.ndarray
    #: The internal-force basis E (d n x n_I), W E = 0, and how its columns are chosen.
    internal_force_basis: np.ndarray
    internal_force_basis_kind: str
    #: The internal force f_I0 (N, in the basis E) and the joint torques tau_0 (N m) at rest.
    internal_force: np.ndarray
    joint_torques: np.ndarray
    #: Every joint angle (rad) in the order of ``joint_names``.
    q: np.ndarray
    joint_names: List[str]
    #: Object position (m) and rotation matrix (3x3), hand frame.
    object_position: np.ndarray
    object_rotation: np.ndarray

    @property
    def N(self) -> np.ndarray:
        """Alias of :attr:`output_controllability`."""
        return self.output_controllability

    @property
    def K(self) -> np.ndarray:
        """Alias of :attr:`stiffness`."""
        return self.stiffness

    @property
    def W(self) -> np.ndarray:
        """Alias of :attr:`grasp_matrix`."""
        return self.grasp_matrix

    @property
    def E(self) -> np.ndarray:
        """Alias of :attr:`internal_force_basis`."""
        return self.internal_force_basis

    @property
    def output_controllability_blocks(self) -> List[np.ndarray]:
        """The blocks of N, each (d, n_q): block k is ``C A^(2k+1) B`` (times ``t^(2k)`` under the
        ``time_scaled`` convention)."""
        nq = self.input_map.shape[1]
        return [self.output_controllability[:, k * nq:(k + 1) * nq] for k in range(self.blocks)]

    @classmethod
    def _from_dict(cls, d: Dict[str, Any]) -> "Matrices":
        def mat(key: str, cols: int = 0) -> np.ndarray:
            m = _f64(d[key])
            return m if m.ndim == 2 else m.reshape(len(d[key]), cols)

        return cls(
            output_controllability=mat("output_controllability"),
            blocks=int(d["blocks"]),
            convention=dict(d["convention"]),
            stiffness_is_zero=bool(d["stiffness_is_zero"]),
            stiffness_model=str(d["stiffness_model"]),
            singular_values=_f64(d["singular_values"]),
            A=mat("a"),
            B=mat("b"),
            C=mat("c"),
            output_map=mat("output_map"),
            input_map=mat("input_map"),
            stiffness=mat("stiffness"),
            gravity_stiffness=mat("gravity_stiffness"),
            mass_system=mat("mass_system"),
            mass_system_inverse=mat("mass_system_inverse"),
            hand_mass_matrix=mat("hand_mass_matrix"),
            object_mass_matrix=mat("object_mass_matrix"),
            jacobian=mat("jacobian"),
            grasp_matrix=mat("grasp_matrix"),
            internal_force_basis=mat("internal_force_basis", 0),
            internal_force_basis_kind=str(d["internal_force_basis_kind"]),
            internal_force=_f64(d["internal_force"]),
            joint_torques=_f64(d["joint_torques"]),
            q=_f64(d["q"]),
            joint_names=list(d["joint_names"]),
            object_position=_f64(d["object_position"]),
            object_rotation=_f64(d["object_rotation"]),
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

    @property
    def runs_index(self) -> Optional[Path]:
        """The index ``runs.json`` of the runs written with ``write_runs=`` (``None`` without)."""
        p = (self._dict or {}).get("runs_index")
        return None if p is None else Path(p)

    def runs(self, as_frame: Optional[bool] = None) -> List[Any]:
        """The runs written with ``write_runs=``, one per run: a dict of float64 columns (the
        trajectory CSV's, SI units as their names say: ``time_s``, ``q_*`` rad, ...) plus ``run``
        and ``seed``; with pandas installed (or ``as_frame=True``) a ``pandas.DataFrame`` of the
        trajectory with ``run`` and ``seed`` in ``attrs``."""
        index_path = self.runs_index
        if index_path is None:
            raise ValueError("no runs were written: call simulate(write_runs=DIR)")
        index = json.loads(index_path.read_text(encoding="utf-8"))
        if as_frame is None:
            try:
                import pandas  # noqa: F401, PLC0415 (optional dependency)

                as_frame = True
            except ImportError:
                as_frame = False
        out: List[Any] = []
        for entry in index["runs"]:
            path = index_path.parent / entry["trajectory_csv"]
            names, rows = _read_csv(path)
            if as_frame:
                import pandas as pd  # noqa: PLC0415 (optional dependency)

                frame = pd.DataFrame(rows, columns=names)
                frame.attrs.update(run=entry["run"], seed=entry["seed"])
                out.append(frame)
            else:
                cols: Dict[str, Any] = {n: rows[:, i] for i, n in enumerate(names)}
                cols.update(run=entry["run"], seed=entry["seed"])
                out.append(cols)
        return out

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
class Robustness:
    """Robustness to model error (``dynshape robustness``): the grasp re-analysed over models
    perturbed by the scenario's ``[uncertainty]``."""

    #: The number of perturbed models and their seed.
    draws: int
    seed: int
    #: Share of the perturbed grasps that stay feasible, in [0, 1].
    feasible_fraction: float
    #: Per draw: feasibility (bool), c, the angle to the precision axis or plane (degrees) and the
    #: success probability (NaN where undefined), shape (draws,).
    feasible: np.ndarray
    condition_number: np.ndarray
    precision_angle_deg: np.ndarray
    success_probability: np.ndarray
    #: The nominal model's c and angle (degrees); None where undefined.
    nominal_condition_number: Optional[float]
    nominal_precision_angle_deg: Optional[float]
    _dict: Dict[str, Any] = field(repr=False)

    def quantiles(self, quantity: str = "condition_number") -> Dict[float, float]:
        """The reported quantiles (5, 25, 50, 75, 95 %) of ``condition_number``,
        ``precision_angle_deg`` or ``success_probability`` over the feasible draws."""
        s = self._dict["robustness"]["distributions"][quantity]
        if s is None:
            return {}
        return dict(zip(s["quantile_levels"], s["quantiles"]))

    @property
    def figures(self) -> List[Figure]:
        """The figures written with ``out=`` (empty without)."""
        return _figures(self._dict.get("figures"))

    def to_dict(self) -> Dict[str, Any]:
        """The JSON object of ``dynshape robustness --json``."""
        return json.loads(json.dumps(self._dict))

    @classmethod
    def _from_dict(cls, d: Dict[str, Any]) -> "Robustness":
        r = d["robustness"]
        per = r["per_draw"]
        col = lambda key: np.array([_opt(x[key]) for x in per], dtype=np.float64)  # noqa: E731
        return cls(
            draws=int(r["distributions"]["draws"]),
            seed=int(r["seed"]),
            feasible_fraction=float(r["distributions"]["feasible_fraction"]),
            feasible=np.array([bool(x["feasible"]) for x in per], dtype=bool),
            condition_number=col("condition_number"),
            precision_angle_deg=col("precision_angle_deg"),
            success_probability=col("success_probability"),
            nominal_condition_number=r["nominal"]["condition_number"],
            nominal_precision_angle_deg=r["nominal"]["precision_angle_deg"],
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
    def _from_dict(cls, d: Dict[str, Any], scenario: Optional["Scenario"] = None) -> "Grasp":
        g = d.get("grasp", d)  # the grasp's fields sit beside `rank`
        pose = g["object_pose"]
        overrides = list(g["analyze_overrides"])
        return cls(
            rank=int(d["rank"]),
            condition_number=float(g["condition_number"]),
            angle_deg=float(g["angle_deg"]),
            object_pose=_f64([pose["x"], pose["y"], pose["phi"]]),
            contact_positions=_f64([c["position"] for c in g["contacts"]]),
            contact_points_object=_f64([c["point_object"] for c in g["contacts"]]),
            joint_angles=[_f64(q) for q in g["joint_angles"]],
            overrides=dict(o.split("=", 1) for o in overrides),
            analysis=Analysis._from_dict(g["analysis"], None if scenario is None else scenario._with(overrides)),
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
    def _from_dict(cls, d: Dict[str, Any], scenario: Optional["Scenario"] = None) -> "SpatialGrasp":
        overrides = list(d["analyze_overrides"])
        return cls(
            rank=int(d["rank"]),
            condition_number=float(d["condition_number"]),
            angle_deg=float(d["angle_deg"]),
            position=_f64(d["position"]),
            rotation_rpy=_f64(d["rotation_rpy"]),
            fingers=list(d["fingers"]),
            contact_positions=_f64([c["position"] for c in d["contacts"]]),
            contact_points_object=_f64([c["point_object"] for c in d["contacts"]]),
            overrides=dict(o.split("=", 1) for o in overrides),
            analysis=Analysis._from_dict(d["analysis"], None if scenario is None else scenario._with(overrides)),
            clearance=d.get("clearance"),
        )


def _grasp_from_dict(d: Dict[str, Any], scenario: Optional["Scenario"] = None) -> Union["Grasp", SpatialGrasp]:
    """A planar planner's grasp, or the 3-D planner's (which gives a ``position``)."""
    return SpatialGrasp._from_dict(d, scenario) if "position" in d else Grasp._from_dict(d, scenario)


@dataclass(frozen=True)
class RefinedGrasp:
    """A grid grasp refined by the continuous local search (``refine=``): the refined grasp, typed
    as the planner's grasps, and where it started."""

    #: Rank among the refined grasps by c (1 = the largest c).
    rank: int
    #: Condition number c of eq. (13) of the refined grasp.
    condition_number: float
    #: The grid grasp it started from: its rank among the grid's grasps, and its c.
    start_rank: int
    start_condition_number: float
    #: ``condition_number / start_condition_number - 1``.
    improvement: float
    #: Whether the local search converged (otherwise its evaluations ran out).
    converged: bool
    #: The refined grasp (``Grasp`` of the planar planner, ``SpatialGrasp`` of the 3-D planner).
    grasp: Union[Grasp, SpatialGrasp]
    _dict: Dict[str, Any] = field(repr=False)

    @property
    def overrides(self) -> Dict[str, str]:
        """The overrides that set the scenario to this grasp (``dynshape analyze --set ...``)."""
        return self.grasp.overrides

    @property
    def analysis(self) -> Analysis:
        """The analysis of the refined grasp."""
        return self.grasp.analysis

    @property
    def c(self) -> float:
        """Alias of :attr:`condition_number`."""
        return self.condition_number

    def to_dict(self) -> Dict[str, Any]:
        """The entry of the plan JSON's ``refined.grasps``."""
        return json.loads(json.dumps(self._dict))


def _refined_from_dict(refined: Optional[Dict[str, Any]], scenario: Optional["Scenario"]) -> List[RefinedGrasp]:
    """The refined grasps of a plan JSON's ``refined`` object, sorted by c, largest first (ties in
    the order of the grid ranks they started from)."""
    entries = list((refined or {}).get("grasps", []))
    entries.sort(key=lambda e: -float(e["condition_number"]))
    out = []
    for rank, e in enumerate(entries, start=1):
        if "grasp" in e:  # the 3-D planner: the grasp is nested
            g = dataclasses.replace(_grasp_from_dict(e["grasp"], scenario), rank=rank)
            start_c = float(e["start_condition_number"])
        else:  # the planar planner: the grasp's fields sit beside the refinement's
            g = Grasp._from_dict({**e, "rank": rank}, scenario)
            start_c = float(e["grid_condition_number"])
        out.append(
            RefinedGrasp(
                rank=rank,
                condition_number=float(e["condition_number"]),
                start_rank=int(e["start_rank"]),
                start_condition_number=start_c,
                improvement=float(e["improvement"]),
                converged=bool(e["converged"]),
                grasp=g,
                _dict=e,
            )
        )
    return out


@dataclass(frozen=True)
class Plan:
    """A planned grasp (``dynshape plan``): the best grasps of the search, best first, and their
    refinement when asked for."""

    #: The best grasps of the search, best first (empty when no candidate survives every stage):
    #: ``Grasp`` of the planar planner, ``SpatialGrasp`` of the 3-D planner.
    top: List[Union[Grasp, SpatialGrasp]]
    #: The refined grasps, largest c first (empty without a refinement).
    refined: List[RefinedGrasp]
    #: Candidates left after each stage of the search.
    counts: Dict[str, Any]
    #: The scenario the plan ran on, with every flag of the call recorded as an override.
    scenario: "Scenario"
    _dict: Dict[str, Any] = field(repr=False)

    @property
    def best(self) -> Optional[Union[Grasp, SpatialGrasp]]:
        """The best grasp found at all, as ``out=`` draws it: the best refined grasp when the
        refinement beat the search's best, else the search's best; ``None`` when none was found."""
        if not self.top:
            return None
        # The library's choice (the JSON's `best_is_refined`); refined grasps are sorted best first.
        if self._dict.get("best_is_refined") and self.refined:
            return self.refined[0].grasp
        return self.top[0]

    @property
    def best_is_refined(self) -> bool:
        """Whether :attr:`best` is a refined grasp."""
        return bool(self.top and self.refined and self.best is self.refined[0].grasp)

    @property
    def refinement(self) -> Optional[Dict[str, Any]]:
        """The refinement's settings and wall-clock time (the JSON's ``refined`` without its
        grasps); ``None`` without a refinement."""
        r = self._dict.get("refined")
        return None if r is None else {k: v for k, v in r.items() if k not in ("grasps", "best")}

    @property
    def figures(self) -> List[Figure]:
        """The figures written with ``out=`` (empty without)."""
        return _figures(self._dict.get("figures"))

    def scenario_of(self, grasp: Union[Grasp, SpatialGrasp, RefinedGrasp, Mapping[str, Any]]) -> "Scenario":
        """The scenario set to ``grasp`` (its object pose and contacts): any grasp of the plan
        (``top``, ``refined``, ``best``), or a grasp's dict of ``to_dict()``."""
        if isinstance(grasp, (Grasp, SpatialGrasp, RefinedGrasp)):
            return self.scenario.with_overrides(grasp.overrides)
        if isinstance(grasp, Mapping):
            g = grasp.get("grasp", grasp)
            if isinstance(g, Mapping) and "analyze_overrides" in g:
                return self.scenario._with(list(g["analyze_overrides"]))
        raise TypeError(
            f"scenario_of takes a grasp of this plan (Grasp, SpatialGrasp or RefinedGrasp), not {type(grasp).__name__}"
        )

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
    def from_dict(
        cls, d: Mapping[str, Any], origin: str = "<dict>", directory: Optional[PathLike] = None
    ) -> "Scenario":
        """A scenario from a dict of its tables (as :meth:`to_dict` returns, or a TOML file read);
        numpy arrays and scalars are taken as lists and numbers.

        A model held in memory comes in too: ``hand.urdf`` may be the URDF text itself (it starts
        with ``<``), a ``pinocchio.Model`` or a ``mujoco.MjModel`` (its kinematic tree and
        inertias, read from its arrays and written as URDF: neither package is needed to rerun;
        see :func:`urdf_from_pinocchio` and :func:`urdf_from_mujoco`; the fingers' ``tip_link``
        and the ``root_link`` name its body frames or bodies), and ``object.shape`` a triangle mesh, ``{"kind": "mesh", "vertices": V,
        "faces": F}`` (V (n, 3) m, F (k, 3) vertex indices from 0, outward counter-clockwise) or
        an object with ``vertices`` and ``faces`` arrays such as a ``trimesh.Trimesh``. They are
        written as files into ``directory`` (``hand-<hash>.urdf``, ``object-<hash>.obj``) with the
        scenario itself (``scenario.toml``), which is the scenario's origin: it reruns from there,
        without Python. Files a URDF names (meshes) are read relative to ``directory``."""
        _check_depth(d, "(scenario dict)")
        d = _without_none(d) if not _holds_models(d) else _without_none(_models_written(d, directory))
        text = _native.json_to_toml(origin, json.dumps(d))
        if directory is not None and _holds_files(d, directory):
            path = Path(directory) / "scenario.toml"
            tmp = path.with_name(f".scenario.toml.tmp-{os.getpid()}")
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, path)  # atomic: a reader sees the old file or the new one
            origin = os.fspath(path)
        return cls(origin, text)

    def with_overrides(self, overrides: Mapping[str, Any], validate: bool = True) -> "Scenario":
        """This scenario with fields set, e.g. ``{"grasp.contacts.0.point.1": 0.015}`` (array
        elements by index; values in the field's SI unit; numpy arrays and scalars are taken). A
        string value is taken as ``--set`` takes it: read as TOML (``"0.015"``, ``"[1, 2]"``), or
        as text when it does not parse (``"negative"``). The overrides are recorded as
        ``path=value``, as ``--set``.

        The scenario is built at once (its files read, every value checked: ``validate=False``
        skips this), so that a bad value raises :class:`ScenarioError` here, naming the field as
        written in ``overrides`` (``grasp.mu``) and the field it reached (``grasp.contacts.0.mu``)."""
        if not isinstance(overrides, Mapping):
            raise TypeError(
                f"with_overrides takes a dict {{field: value}}, e.g. {{'grasp.mu': 0.8}}, not {type(overrides).__name__}"
            )
        extra = []
        for k, v in overrides.items():
            if not isinstance(k, str) or not k:
                raise TypeError(f"an override's field is a dotted path text such as 'grasp.mu', not {k!r}")
            _check_depth(v, k)
            extra.append(f"{k}={v if isinstance(v, str) else _toml_literal(v)}")
        out = Scenario(self._origin, self._text, self._overrides + extra)
        if validate:
            out._check([str(k) for k in overrides])
        return out

    def _check(self, written: Sequence[str] = ()) -> None:
        """Build the scenario (files read, values checked); a ``ScenarioError`` names the field of
        ``written`` (the user's overrides) that led to the error when the library names another."""
        try:
            _native.check(self._origin, self._text, self._overrides)
        except ScenarioError as e:
            user = _written_field(e.field, written)
            if user is None or user == e.field:
                raise
            text = f"{e.origin}: field `{user}` (at `{e.field}`): {e.problem}" + (f"\n  fix: {e.fix}" if e.fix else "")
            raise ScenarioError(text, e.origin, user, e.problem, e.fix) from e

    def _with(self, overrides: Sequence[str]) -> "Scenario":
        """This scenario with ``path=value`` overrides after its own."""
        return Scenario(self._origin, self._text, self._overrides + list(overrides))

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
        d = json.loads(_native.analyze(self._origin, self._text, self._overrides, _out(out)))
        return Analysis._from_dict(d, self)

    def matrices(self) -> Matrices:
        """The matrices the library builds to analyse this scenario's grasp (:class:`Matrices`:
        N, A, B, C, K, W, E, M_H, M_sys, J, ...); raises ``ValueError`` with the reason when the
        grasp cannot be placed (``analyze()`` then reports it as infeasible)."""
        text, why = _native.matrices(self._origin, self._text, self._overrides)
        if text is None:
            raise ValueError(f"{self._origin}: the grasp cannot be placed, so it has no matrices: {why}")
        return Matrices._from_dict(json.loads(text))

    def simulate(
        self,
        runs: Optional[int] = None,
        seed: Optional[int] = None,
        out: Optional[PathLike] = None,
        progress: ProgressArg = None,
        write_runs: Optional[PathLike] = None,
    ) -> Simulation:
        """Monte Carlo simulation of eq. (7) (``dynshape simulate``): ``runs`` runs (default
        ``disturbance.runs``) from the recorded ``seed`` (default ``disturbance.seed``), each from
        rest over ``disturbance.horizon_s`` seconds. With ``out``, the grasp and scatter figures;
        with ``write_runs``, every run's disturbance and trajectory as CSV files and their index
        ``runs.json`` in that folder (``--write-runs``), read back by :meth:`Simulation.runs`."""
        ov = list(self._overrides)
        if runs is not None:
            ov.append(f"disturbance.runs={int(runs)}")
        if seed is not None:
            ov.append(f"disturbance.seed={int(seed)}")
        wr = _out(write_runs)
        text, reason = _run_with_progress(
            progress, lambda p: _native.simulate(self._origin, self._text, ov, _out(out), p, wr)
        )
        return Simulation._from_dict(None if text is None else json.loads(text), reason)

    def robustness(
        self,
        draws: Optional[int] = None,
        seed: Optional[int] = None,
        out: Optional[PathLike] = None,
        progress: ProgressArg = None,
    ) -> Robustness:
        """Robustness to model error (``dynshape robustness``): ``draws`` models (default
        ``uncertainty.draws``) perturbed by the scenario's ``[uncertainty]`` from the recorded
        ``seed`` (default ``uncertainty.seed``), each analysed; per-draw c and angle as numpy
        arrays, the quantiles, the share that stays feasible. With ``out``, the figure."""
        text = _run_with_progress(
            progress,
            lambda p: _native.robustness(
                self._origin,
                self._text,
                list(self._overrides),
                None if draws is None else int(draws),
                None if seed is None else int(seed),
                _out(out),
                p,
            ),
        )
        return Robustness._from_dict(json.loads(text))

    def map(
        self,
        x: Optional[str] = None,
        x_range: Union[None, str, Sequence[float]] = None,
        y: Optional[str] = None,
        y_range: Union[None, str, Sequence[float]] = None,
        out: Optional[PathLike] = None,
        progress: ProgressArg = None,
    ) -> Map:
        """The map of Fig. 5 (``dynshape map``): c and the max singular vector over the grid of the
        fields ``x`` and ``y`` (``(start, stop, step)`` in the fields' unit, m for positions). A
        planar scenario maps by default the two contact heights over +-1.5 cm in 0.15 cm steps
        (the paper's Fig. 5); a spatial scenario has no such default: name both fields and their
        ranges, e.g. ``x="object.pose.position.0", x_range=(-0.005, 0.005, 0.001)``."""
        given = [v is not None for v in (x, x_range, y, y_range)]
        if not all(given):
            dimension = self.to_dict().get("dimension", "planar")
            if dimension != "planar":
                missing = [n for n, g in zip(("x", "x_range", "y", "y_range"), given) if not g]
                raise ScenarioError(
                    f"{self._origin}: map() of a {dimension} scenario needs both fields and their ranges "
                    f"(missing: {', '.join(missing)})\n  fix: e.g. map(x=\"object.pose.position.0\", "
                    "x_range=(-0.005, 0.005, 0.001), y=\"object.pose.position.1\", y_range=(-0.005, 0.005, 0.001))",
                    self._origin, "", f"map() of a {dimension} scenario needs both fields and their ranges",
                    "name x, x_range, y and y_range",
                )
            paper = (-0.015, 0.015, 0.0015)
            x = "grasp.contacts.0.point.1" if x is None else x
            y = "grasp.contacts.1.point.1" if y is None else y
            x_range = paper if x_range is None else x_range
            y_range = paper if y_range is None else y_range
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
        refine: Union[None, bool, int] = None,
        budget: Union[None, int, str] = None,
        refine_evaluations: Optional[int] = None,
        out: Optional[PathLike] = None,
        progress: ProgressArg = None,
    ) -> Plan:
        """Plan a grasp (``dynshape plan``, the paper's Section V) over the scenario's ``[plan]``
        grid (a spatial scenario: the 3-D planner over its poses, finger subsets and mesh
        contacts, its grasps ``SpatialGrasp``).

        - ``top``: how many grasps to report (``--top``, ``plan.top_k``).
        - ``paper_literal``: drop the collision checks (``--paper-literal``).
        - ``refine``: ``None`` as the scenario says (``plan.refine_starts``); ``False`` (or 0) no
          refinement; ``True`` refines the best 3 grasps (``--refine``); ``n`` the best n
          (``--refine=n``).
        - ``budget``: the 3-D search's budget, as ``--budget``: an int of candidate evaluations
          (``plan.budget_evaluations``) or a text, ``"5s"`` for seconds (``plan.budget_s``) or
          ``"20000"``; refused for a planar scenario (its grid is searched whole).
        - ``refine_evaluations``: evaluations per refinement start (``plan.refine_evaluations``).
        - ``out``: draw the best grasp (:attr:`Plan.best`) and its scatter into this folder.
        """
        ov, asked, starts, budget_text = self._plan_arguments(refine, budget, refine_evaluations)
        text = _run_with_progress(
            progress,
            lambda p: _native.plan(
                self._origin, self._text, ov, top, bool(paper_literal), (asked, starts), budget_text, _out(out), p
            ),
        )
        return self._plan_from_json(text)

    def _plan_arguments(
        self,
        refine: Union[None, bool, int],
        budget: Union[None, int, str],
        refine_evaluations: Optional[int],
    ) -> Tuple[List[str], bool, Optional[int], Optional[str]]:
        """:meth:`plan`'s ``refine``, ``budget`` and ``refine_evaluations`` checked, as the
        extension takes them: ``(overrides, refine asked, refine starts, budget text)``."""
        ov = list(self._overrides)
        if refine is None:
            asked, starts = False, None
        elif isinstance(refine, bool):
            asked, starts = refine, None
            if not refine:
                ov.append("plan.refine_starts=0")
        elif isinstance(refine, (int, np.integer)) and refine >= 0:
            asked, starts = int(refine) > 0, int(refine)
            if refine == 0:
                ov.append("plan.refine_starts=0")
        else:
            raise ValueError(f"refine={refine!r}: give None (the scenario's), False, True or a number of starts >= 0")
        if budget is None:
            budget_text = None
        elif isinstance(budget, bool) or not isinstance(budget, (int, np.integer, str)):
            raise TypeError(
                f"budget={budget!r}: give candidate evaluations as an int (20000) or seconds as a text ('5s'), "
                "as --budget takes it"
            )
        else:
            budget_text = str(budget) if isinstance(budget, str) else str(int(budget))
        if refine_evaluations is not None:
            if isinstance(refine_evaluations, bool) or not isinstance(refine_evaluations, (int, np.integer)):
                raise TypeError(f"refine_evaluations={refine_evaluations!r}: give an int (plan.refine_evaluations)")
            ov.append(f"plan.refine_evaluations={int(refine_evaluations)}")
        return ov, asked, starts, budget_text

    def _plan_from_json(self, text: str) -> Plan:
        """The :class:`Plan` of a plan's JSON text (``dynshape plan --json``, ``dynshape merge
        --json``) of this scenario."""
        d = json.loads(text)
        scenario = Scenario(self._origin, self._text, d["overrides"])
        return Plan(
            top=[_grasp_from_dict(g, scenario) for g in d["top"]],
            refined=_refined_from_dict(d.get("refined"), scenario),
            counts=d["counts"],
            scenario=scenario,
            _dict=d,
        )
