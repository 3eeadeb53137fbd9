"""The claim checked with real contacts: dynshape's rigid-contact prediction against MuJoCo.

dynshape's model holds every contact rigid (eq. (1): no rolling, no sliding). This example builds
a MuJoCo scene from a dynshape scenario, with fingertip spheres, the object's geometry and Coulomb
friction, holds the grasp with the rest torques dynshape reports (eq. (7) at rest: the
equilibrium torques with the internal-force grip), replays the joint-torque disturbances of
``Scenario.simulate(write_runs=DIR)`` run by run, and compares the task point's scatter with
dynshape's prediction and its own Monte Carlo, for the nominal grasp and the planned best, on
``trifinger_peg`` (3-D) and ``peg`` (planar). It then scales the disturbance up and reports where
the contacts start to slip.

    pip install ./python mujoco matplotlib        # or: pip install "./python[mujoco]"
    python examples/python/real_contacts_mujoco.py [--out DIR] [--quick]

Writes ``summary.json``, ``scatter.png`` (with matplotlib) and the MuJoCo scenes (``*.xml``)
into ``DIR`` (default ``out/real-contacts``) and prints a table. ``--quick`` (few runs, a 5 ms
horizon, a small planning budget) is what CI runs.

The MuJoCo scene (what is the same as dynshape's model, and what is not):
- the hand's kinematic chains, joint axes, link masses and inertias as dynshape reads them: a URDF
  hand is converted to MJCF body by body (joint origins, axes, inertials at full precision; fixed
  links kept as welded bodies), a hand written in the scenario from its resolved link fields; the
  joint-space mass matrix and the fingertip positions at the analysed joint angles are checked
  against dynshape's (``model_check`` in the summary); joint limits, damping and friction are left
  out (dynshape's dynamics has none);
- fingertip spheres of the scenario's ``tip_radius`` centred at the tip point; a point fingertip
  (radius 0, the planar built-ins) becomes a sphere of ``--point-tip-radius`` whose surface
  touches the contact point (centre at ``c + r n``): the same contact point, but the sphere
  rolls, which the model's point fixed in the fingertip does not (less so the smaller the sphere);
- the object: a mesh object's triangle mesh, which MuJoCo collides as its convex hull (the
  16 mm Factory peg is convex: no vertex lies more than 7 nm outside a face's plane); a planar polygon extruded along z by ``--planar-depth``,
  decomposed into convex pieces when it is not convex; its mass, centre of mass and inertia are
  dynshape's (``object_mass_matrix``);
- planar scenarios: fingers with hinges about z and the object on x and y slides and a z hinge,
  so that every motion stays in the plane;
- friction: elliptic cones, ``condim = 3`` (sliding friction only, no torsional or rolling
  friction: the point contact of the model), the contact's ``mu``; gravity as the scenario says;
- soft contacts: MuJoCo's contacts are stiff springs, not constraints; ``solref`` (time constant,
  damping ratio) and ``solimp`` are stated in the summary, with the normal stiffness they give at
  the settled grasp (N/m); the friction is regularised too (``impratio``), and MuJoCo's
  ``noslip`` iterations can remove the creep it otherwise allows; the summary's
  ``sensitivity_nominal`` repeats the nominal comparison with other time constants, time steps and
  integrators (``--no-sensitivity`` skips it);
- the hold: the fingers are first pressed by the rest torques into the object held still (for
  ``max(20 ms, 30 time constants)``; the contacts' damping settles them) until the contact forces
  are the rest forces (``settled_force_rel_error``); then the object is released and the rest
  torques alone hold it; ``hold`` reports the task point's drift over the horizon without
  disturbance.

Slip: a contact is on its friction cone when ``|f_t| >= 0.999 mu f_n`` (MuJoCo's friction then
lets it slide), and broken when the sphere carries no normal force (off the object); each run
records the steps of both and the contacts' sliding distances (the integral of the tangential
relative velocity). The rigid
model's slip is dynshape's own: the runs whose contact force left the cone (``friction_events``
of ``simulate``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

import dynshape

try:
    import mujoco
except ImportError:  # pragma: no cover - the message is the point
    mujoco = None

# --- small geometry -------------------------------------------------------------------------------


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` (URDF's and dynshape's roll, pitch, yaw), rad."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rotz(a: float) -> np.ndarray:
    return rpy_matrix([0.0, 0.0, a])


def quat_wxyz(m: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z) of a rotation matrix."""
    q = np.empty(4)
    t = np.trace(m)
    if t > 0:
        s = math.sqrt(1.0 + t) * 2
        q[:] = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 0.0)) * 2
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    return q / np.linalg.norm(q)


def fmt(v: Any) -> str:
    """Numbers as MJCF text, every digit kept (``repr`` reads back to the same float)."""
    return " ".join(repr(float(x)) for x in np.ravel(v))


def full_inertia(i: np.ndarray) -> str:
    """MJCF's ``fullinertia``: ``ixx iyy izz ixy ixz iyz`` of a 3x3 tensor (kg m^2)."""
    return fmt([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]])


def inertia_tensor(values: Sequence[float]) -> np.ndarray:
    """A scenario's inertia: principal moments ``[ixx, iyy, izz]`` or the tensor entries
    ``[ixx, iyy, izz, ixy, ixz, iyz]``."""
    v = [float(x) for x in values]
    if len(v) == 3:
        return np.diag(v)
    if len(v) == 6:
        return np.array([[v[0], v[3], v[4]], [v[3], v[1], v[5]], [v[4], v[5], v[2]]])
    raise ValueError(f"an inertia is 3 principal moments or 6 tensor entries, not {len(v)} numbers")


#: The smallest principal moment written for a body (kg m^2): MuJoCo refuses a moving body with a
#: zero moment; the paper's thin rods have none about their axis, which no planar motion uses.
MIN_MOMENT = 1e-12


def _inertial(body: ET.Element, mass: float, com: np.ndarray, inertia: np.ndarray) -> None:
    """Give ``body`` its mass properties (none for a massless body: MuJoCo takes no zero inertia,
    and with ``inertiafromgeom = false`` its geoms add none)."""
    if mass <= 0:
        return
    lam, vec = np.linalg.eigh(np.array(inertia, dtype=float))
    i = vec @ np.diag(np.maximum(lam, MIN_MOMENT)) @ vec.T
    body.append(ET.Element("inertial", pos=fmt(com), mass=repr(float(mass)), fullinertia=full_inertia(i)))


# --- the hand as MJCF bodies ----------------------------------------------------------------------


@dataclass
class HandBodies:
    """The hand's bodies (children of the world, whose frame is dynshape's hand frame) and, per
    finger, the body carrying its fingertip and the tip point in that body's frame (m)."""

    bodies: List[ET.Element]
    tip_bodies: List[str]
    tip_points: List[np.ndarray]


def _origin(el: Optional[ET.Element]) -> Tuple[np.ndarray, np.ndarray]:
    if el is None:
        return np.zeros(3), np.eye(3)
    xyz = np.array([float(v) for v in el.get("xyz", "0 0 0").split()])
    rpy = [float(v) for v in el.get("rpy", "0 0 0").split()]
    return xyz, rpy_matrix(rpy)


def urdf_hand(urdf_text: str, hand: Dict[str, Any]) -> HandBodies:
    """The fingers of a URDF hand as MJCF bodies: the chains from ``hand.root_link`` to each
    ``tip_link``, with every link welded to a chain link by fixed joints (they carry mass, as
    dynshape folds them); the root placed at ``hand.root_pose``."""
    robot = ET.fromstring(urdf_text)
    links = {l.get("name"): l for l in robot.findall("link")}
    joints = {}
    for j in robot.findall("joint"):
        joints[j.find("child").get("link")] = j
    root = hand["root_link"]
    chain = set()
    for f in hand["fingers"]:
        link = f["tip_link"]
        while link != root:
            if link not in joints:
                raise ValueError(f"URDF: the tip link `{f['tip_link']}` does not hang below `{root}`")
            chain.add(link)
            j = joints[link]
            if j.get("type") not in ("revolute", "continuous", "fixed"):
                raise ValueError(f"URDF joint `{j.get('name')}`: only revolute, continuous and fixed joints on a finger")
            link = j.find("parent").get("link")
    children: Dict[str, List[ET.Element]] = {}
    for child, j in joints.items():
        children.setdefault(j.find("parent").get("link"), []).append(j)

    def body(name: str, joint: Optional[ET.Element]) -> ET.Element:
        b = ET.Element("body", name=name)
        if joint is not None:
            xyz, rot = _origin(joint.find("origin"))
            b.set("pos", fmt(xyz))
            b.set("quat", fmt(quat_wxyz(rot)))
        inertial = links[name].find("inertial")
        if inertial is not None and inertial.find("mass") is not None:
            xyz, rot = _origin(inertial.find("origin"))
            mass = float(inertial.find("mass").get("value"))
            ie = inertial.find("inertia")
            g = lambda k: float(ie.get(k, "0"))  # noqa: E731
            i = np.array([[g("ixx"), g("ixy"), g("ixz")], [g("ixy"), g("iyy"), g("iyz")], [g("ixz"), g("iyz"), g("izz")]])
            _inertial(b, mass, xyz, rot @ i @ rot.T)
        if joint is not None and joint.get("type") in ("revolute", "continuous"):
            axis_el = joint.find("axis")
            axis = np.array([float(v) for v in (axis_el.get("xyz") if axis_el is not None else "1 0 0").split()])
            b.append(ET.Element("joint", name=joint.get("name"), type="hinge", axis=fmt(axis / np.linalg.norm(axis))))
        for j in children.get(name, []):
            c = j.find("child").get("link")
            if c in chain or (name in chain and j.get("type") == "fixed"):
                b.append(body(c, j))
        return b

    rb = body(root, None)
    pose = hand.get("root_pose") or {}
    rb.set("pos", fmt(pose.get("position", [0.0, 0.0, 0.0])))
    rb.set("quat", fmt(quat_wxyz(rpy_matrix(pose.get("rotation", [0.0, 0.0, 0.0])))))
    tips = [np.asarray(f.get("tip_offset") or [0.0, 0.0, 0.0], dtype=float) for f in hand["fingers"]]
    return HandBodies([rb], [f["tip_link"] for f in hand["fingers"]], tips)


def links_hand(hand: Dict[str, Any], planar: bool, joint_names: List[str]) -> HandBodies:
    """A hand written in the scenario (``[[hand.fingers]]`` with ``links``) as MJCF bodies, from
    the resolved link fields: each link's frame at its joint (the parent's end ``(length, 0, 0)``
    moved by ``origin_xyz``/``origin_rpy``), extending along its x axis."""
    bodies, tip_bodies, tips = [], [], []
    names = iter(joint_names)
    for fi, f in enumerate(hand["fingers"]):
        base = np.zeros(3)
        base[: len(f["base"])] = f["base"]
        rot = f.get("base_rotation") or ([0.0] if planar else [0.0, 0.0, 0.0])
        base_r = rotz(rot[0]) if planar else rpy_matrix(rot)
        parent = ET.Element("body", name=f"{f['name']}_base", pos=fmt(base), quat=fmt(quat_wxyz(base_r)))
        bodies.append(parent)
        prev_len = 0.0
        for li, link in enumerate(f["links"]):
            xyz = np.zeros(3)
            o = link.get("origin_xyz") or [0.0, 0.0, 0.0]
            xyz[: len(o)] = o
            rpy = link.get("origin_rpy") or [0.0, 0.0, 0.0]
            if planar and len(rpy) == 1:
                rpy = [0.0, 0.0, rpy[0]]
            name = f"{f['name']}_link{li}"
            b = ET.SubElement(parent, "body", name=name, pos=fmt(xyz + [prev_len, 0.0, 0.0]), quat=fmt(quat_wxyz(rpy_matrix(rpy))))
            length = float(link["length"])
            mass = float(link["mass"]) if link.get("mass") is not None else float(hand["line_density"]) * length
            com = np.asarray(link.get("com") or [length / 2, 0.0, 0.0], dtype=float)
            inertia = inertia_tensor(link.get("inertia") or [0.0, mass * length**2 / 12, mass * length**2 / 12])
            _inertial(b, mass, com, inertia)
            axis = np.asarray(link.get("axis") or [0.0, 0.0, 1.0], dtype=float)
            b.append(ET.Element("joint", name=next(names), type="hinge", axis=fmt(axis / np.linalg.norm(axis))))
            parent, prev_len = b, length
        off = np.zeros(3)
        o = f.get("tip_offset") or [0.0, 0.0, 0.0]
        off[: len(o)] = o
        tip_bodies.append(parent.get("name"))
        tips.append(np.array([prev_len, 0.0, 0.0]) + off)
    return HandBodies(bodies, tip_bodies, tips)


# --- the object -----------------------------------------------------------------------------------


def read_obj(path: Path, scale: float) -> Tuple[np.ndarray, np.ndarray]:
    """Vertices (m) and triangles (fanned polygons) of a Wavefront OBJ file."""
    v, f = [], []
    for line in path.read_text(encoding="utf-8").splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            v.append([float(x) * scale for x in parts[1:4]])
        elif parts[0] == "f":
            idx = [int(p.split("/")[0]) for p in parts[1:]]
            idx = [i - 1 if i > 0 else len(v) + i for i in idx]
            f.extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
    return np.array(v, dtype=float), np.array(f, dtype=np.int64)


def _cross2(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _is_convex(poly: np.ndarray) -> bool:
    n = len(poly)
    return all(_cross2(poly[i], poly[(i + 1) % n], poly[(i + 2) % n]) >= -1e-15 for i in range(n))


def convex_pieces(vertices: np.ndarray) -> List[np.ndarray]:
    """A simple polygon (counter-clockwise) as convex polygons: ear clipping, then merging
    neighbouring pieces while their union stays convex (Hertel-Mehlhorn), from each starting
    vertex; the fewest pieces found."""
    poly = np.asarray(vertices, dtype=float)
    if _is_convex(poly):
        return [poly]
    best: Optional[List[np.ndarray]] = None
    for start in range(len(poly)):
        pieces = _clip_and_merge(np.roll(poly, -start, axis=0))
        if best is None or len(pieces) < len(best):
            best = pieces
    return best


def _clip_and_merge(vertices: np.ndarray) -> List[np.ndarray]:
    poly = [np.asarray(p, dtype=float) for p in vertices]
    idx = list(range(len(poly)))
    tris = []
    while len(idx) > 3:
        for k in range(len(idx)):
            a, b, c = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            if _cross2(poly[a], poly[b], poly[c]) <= 1e-15:
                continue
            # A vertex inside the ear or on its boundary (a reflex vertex on the diagonal) blocks it.
            inside = any(
                min(_cross2(poly[a], poly[b], poly[p]), _cross2(poly[b], poly[c], poly[p]), _cross2(poly[c], poly[a], poly[p])) >= -1e-15
                for p in idx if p not in (a, b, c) and not any(np.array_equal(poly[p], poly[v]) for v in (a, b, c))
            )
            if not inside:
                tris.append([a, b, c])
                idx.pop(k)
                break
        else:
            rest = np.array([poly[k] for k in idx])
            if abs(sum(_cross2(rest[0], rest[k], rest[k + 1]) for k in range(1, len(rest) - 1))) < 1e-15:
                idx = []  # what is left has no area (collinear vertices)
                break
            raise ValueError("the polygon could not be triangulated (is it simple?)")
    if len(idx) == 3 and abs(_cross2(poly[idx[0]], poly[idx[1]], poly[idx[2]])) > 1e-15:
        tris.append(idx)
    pieces = [list(t) for t in tris]
    merged = True
    while merged:
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                u = _merge(pieces[i], pieces[j])
                if u is not None and _is_convex(np.array([poly[k] for k in u])):
                    pieces[i] = u
                    pieces.pop(j)
                    merged = True
                    break
            if merged:
                break
    return [np.array([poly[k] for k in p]) for p in pieces]


def _merge(a: List[int], b: List[int]) -> Optional[List[int]]:
    """The union of two counter-clockwise index polygons sharing an edge, or ``None``."""
    for i in range(len(a)):
        p, q = a[i], a[(i + 1) % len(a)]
        for j in range(len(b)):
            if b[j] == q and b[(j + 1) % len(b)] == p:
                rest = [b[(j + 2 + k) % len(b)] for k in range(len(b) - 2)]
                return a[: i + 1] + rest + a[i + 1:]
    return None


def prism_mesh(poly: np.ndarray, depth: float) -> Tuple[np.ndarray, np.ndarray]:
    """A convex polygon extruded along z over ``[-depth/2, depth/2]``: vertices and triangles."""
    n = len(poly)
    v = np.array([[x, y, -depth / 2] for x, y in poly] + [[x, y, depth / 2] for x, y in poly])
    f = [[0, k + 1, k] for k in range(1, n - 1)] + [[n, n + k, n + k + 1] for k in range(1, n - 1)]
    for k in range(n):
        k2 = (k + 1) % n
        f += [[k, k2, n + k2], [k, n + k2, n + k]]
    return v, np.array(f)


def regular_polygon(shape: Dict[str, Any]) -> np.ndarray:
    n, r, a0 = int(shape["sides"]), float(shape["circumradius"]), float(shape.get("first_vertex_angle") or 0.0)
    return np.array([[r * math.cos(a0 + 2 * math.pi * k / n), r * math.sin(a0 + 2 * math.pi * k / n)] for k in range(n)])


def ccw(poly: np.ndarray) -> np.ndarray:
    area = 0.5 * sum(_cross2(np.zeros(2), poly[i], poly[(i + 1) % len(poly)]) for i in range(len(poly)))
    return poly if area > 0 else np.concatenate([poly[:1], poly[1:][::-1]])


def object_geoms(obj: Dict[str, Any], root: Path, planar: bool, depth: float) -> Tuple[List[Tuple[str, np.ndarray, np.ndarray]], str]:
    """The object's collision geometry in its shape frame, as convex meshes ``(name, V, F)``, and
    what it is (for the summary)."""
    shape = obj["shape"]
    kind = shape["kind"]
    if kind == "mesh":
        file = Path(shape["file"])
        if file.suffix.lower() != ".obj":
            raise ValueError(f"object.shape.file `{file}`: this example reads OBJ meshes; convert the file to OBJ")
        scale = shape.get("scale") or {"m": 1.0, "cm": 0.01, "mm": 0.001}[shape.get("units") or "m"]
        v, f = read_obj(file if file.is_absolute() else root / file, float(scale))
        return [("object_mesh", v, f)], f"the triangle mesh `{file.name}` ({len(v)} vertices, {len(f)} triangles), collided by MuJoCo as its convex hull"
    if kind in ("polygon", "regular_polygon", "prism"):
        poly = np.asarray(shape["vertices"], dtype=float) if kind != "regular_polygon" else regular_polygon(shape)
        poly = ccw(poly)
        d = float(shape["depth"]) if kind == "prism" else depth
        pieces = convex_pieces(poly)
        meshes = [(f"object_piece{i}", *prism_mesh(p, d)) for i, p in enumerate(pieces)]
        what = f"the {kind} extruded over {d * 1e3:.1f} mm in z" + (
            f", as {len(pieces)} convex pieces (ear clipping, merged while convex)" if len(pieces) > 1 else " (convex, one piece)"
        )
        return meshes, what
    if kind == "box":
        sx, sy, sz = (float(x) / 2 for x in shape["size"])
        v = np.array([[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)])
        return [("object_box", v, np.zeros((0, 3), dtype=np.int64))], "the box (its 8 corners' hull)"
    if kind == "convex_polyhedron":
        v = np.asarray(shape["vertices"], dtype=float)
        return [("object_hull", v, np.zeros((0, 3), dtype=np.int64))], "the convex hull of the vertices"
    raise ValueError(f"object.shape.kind `{kind}`: not handled by this example")


# --- the MuJoCo scene -----------------------------------------------------------------------------


@dataclass(frozen=True)
class ContactModel:
    """MuJoCo's settings for the scene (SI units). The defaults stiffen MuJoCo's soft contacts
    far enough that the task point's scatter over the 10 ms horizon matches the rigid model at
    small disturbances (the summary's ``sensitivity_nominal`` shows how much each one matters)."""

    #: Integration step, s (dynshape's step and the disturbance's sample period: 1e-5 s).
    timestep: float = 1e-5
    #: ``"Euler"`` (semi-implicit), ``"RK4"``, ``"implicit"`` or ``"implicitfast"``.
    integrator: str = "Euler"
    #: ``solref``: the contact's time constant (s) and damping ratio.
    timeconst: float = 1e-4
    dampratio: float = 1.0
    #: ``solimp``: impedance at zero and at ``width`` penetration, ``width`` (m), midpoint, power.
    solimp: Tuple[float, float, float, float, float] = (0.99, 0.999, 1e-4, 0.5, 2.0)
    #: Ratio of the frictional to the normal impedance (elliptic cones): larger is stiffer friction.
    impratio: float = 10.0
    #: MuJoCo's noslip iterations (0: none; the friction then creeps slowly under load).
    noslip_iterations: int = 0
    #: Radius of the sphere that stands for a point fingertip (``tip_radius = 0``), m.
    point_tip_radius: float = 0.0005
    #: Thickness of the extruded planar object, m.
    planar_depth: float = 0.02
    #: Constraint solver iterations and tolerance.
    iterations: int = 100
    tolerance: float = 1e-12


@dataclass
class Scene:
    """A compiled MuJoCo scene of one grasp, and where dynshape's quantities are in it."""

    xml: str
    model: Any
    planar: bool
    #: dof addresses of dynshape's joints, in ``Analysis.joint_names`` order.
    hand_dofs: np.ndarray
    hand_qpos: np.ndarray
    object_qpos: np.ndarray
    object_dofs: np.ndarray
    object_qpos0: np.ndarray
    tip_geoms: List[int]
    object_geoms: List[int]
    task_site: int
    mu: List[float]
    geometry: str
    check: Dict[str, float]


def _root_folder(scenario: "dynshape.Scenario", d: Dict[str, Any]) -> Path:
    if d.get("builtin_files"):
        return dynshape.data_path()
    return Path(scenario.origin).resolve().parent


def build_scene(scenario: "dynshape.Scenario", analysis: "dynshape.Analysis", matrices: "dynshape.Matrices", cm: ContactModel) -> Scene:
    """The MuJoCo scene of ``scenario``'s grasp (``analysis``): see the module's docstring."""
    d = scenario.to_dict()
    planar = d["dimension"] == "planar"
    if d.get("motion_plane") is not None:
        raise ValueError("motion_plane: this example builds planar scenes in the x-y plane only")
    root = _root_folder(scenario, d)
    hand = d["hand"]
    if hand.get("urdf"):
        hb = urdf_hand((root / hand["urdf"]).read_text(encoding="utf-8"), hand)
    elif hand.get("mjcf"):
        raise ValueError("hand.mjcf: this example converts URDF hands and hands written in the scenario")
    else:
        hb = links_hand(hand, planar, analysis.joint_names)
    radii = [float(f.get("tip_radius") or 0.0) for f in hand["fingers"]]
    mu = [float(c.get("mu", d["grasp"]["mu"])) for c in d["grasp"]["contacts"]]
    used = d["grasp"].get("fingers") or [f["name"] for f in hand["fingers"]]
    if len(used) != len(hand["fingers"]):
        raise ValueError("grasp.fingers: this example needs every finger of the hand to touch the object")

    def pad(v: Sequence[float]) -> np.ndarray:
        out = np.zeros(3)
        out[: len(v)] = v
        return out

    # The object: mass, centre of mass and inertia as dynshape resolved them.
    rot = analysis.object_rotation
    task_shape = pad(d["task"]["point"])
    body_pos = pad(analysis.task_point) - rot @ task_shape
    com_shape = rot.T @ (pad(analysis.object_position) - body_pos)
    mo = matrices.object_mass_matrix
    if planar:
        # Moments about x and y play no part in planar motion: those of the extruded plate.
        side = mo[2, 2] / 2 + analysis.object_mass_kg * cm.planar_depth**2 / 12
        inertia = np.diag([side, side, mo[2, 2]])
    else:
        inertia = rot.T @ mo[3:, 3:] @ rot
    meshes, geometry = object_geoms(d["object"], root, planar, cm.planar_depth)

    def xml_text(centres: List[np.ndarray]) -> str:
        m = ET.Element("mujoco", model=f"dynshape-{d.get('name') or 'scenario'}")
        ET.SubElement(m, "compiler", angle="radian", inertiafromgeom="false")
        g = pad(d.get("gravity") or [0.0, 0.0, 0.0])
        ET.SubElement(
            m, "option", timestep=repr(cm.timestep), integrator=cm.integrator, gravity=fmt(g), cone="elliptic",
            impratio=repr(cm.impratio), solver="Newton", iterations=str(cm.iterations), tolerance=repr(cm.tolerance),
            noslip_iterations=str(cm.noslip_iterations),
        )
        default = ET.SubElement(m, "default")
        ET.SubElement(
            default, "geom", contype="0", conaffinity="0", condim="3", margin="0", gap="0",
            solref=fmt([cm.timeconst, cm.dampratio]), solimp=fmt(cm.solimp),
        )
        asset = ET.SubElement(m, "asset")
        for name, v, f in meshes:
            attrs = {"name": name, "vertex": fmt(v)}
            if len(f):
                attrs["face"] = " ".join(str(int(i)) for i in np.ravel(f))
            ET.SubElement(asset, "mesh", **attrs)
        world = ET.SubElement(m, "worldbody")
        for b in hb.bodies:
            world.append(b)
        for i, (tb, c) in enumerate(zip(hb.tip_bodies, centres)):
            body = next(e for e in world.iter("body") if e.get("name") == tb)
            ET.SubElement(
                body, "geom", name=f"tip{i}", type="sphere", size=repr(radii[i] or cm.point_tip_radius), pos=fmt(c),
                contype="1", conaffinity="0", friction=fmt([mu[i], 0.0, 0.0]),
            )
        ob = ET.SubElement(world, "body", name="object", pos=fmt(body_pos), quat=fmt(quat_wxyz(rot)))
        if planar:
            ET.SubElement(ob, "joint", name="object_x", type="slide", axis="1 0 0")
            ET.SubElement(ob, "joint", name="object_y", type="slide", axis="0 1 0")
            ET.SubElement(ob, "joint", name="object_phi", type="hinge", axis="0 0 1", pos=fmt(com_shape))
        else:
            ET.SubElement(ob, "freejoint", name="object")
        _inertial(ob, analysis.object_mass_kg, com_shape, inertia)
        for name, _, _ in meshes:
            ET.SubElement(ob, "geom", name=name, type="mesh", mesh=name, contype="0", conaffinity="1", friction="0 0 0")
        ET.SubElement(ob, "site", name="task", pos=fmt(task_shape), size="0.001")
        return ET.tostring(m, encoding="unicode")

    centres = [p.copy() for p in hb.tip_points]
    # The first pass gives the tip links' orientations (for the point tips' spheres); the second
    # builds on a fresh copy of the hand's bodies, which the first pass's geoms were added to.
    pristine = [ET.fromstring(ET.tostring(b)) for b in hb.bodies]
    model = mujoco.MjModel.from_xml_string(xml_text(centres))
    data = mujoco.MjData(model)
    hand_j = [model.joint(n).id for n in analysis.joint_names]
    hand_qpos = np.array([model.jnt_qposadr[j] for j in hand_j])
    data.qpos[hand_qpos] = analysis.q
    mujoco.mj_kinematics(model, data)
    contacts = analysis.to_dict()["contacts"]
    for i, tb in enumerate(hb.tip_bodies):
        if radii[i] == 0.0:
            r_tip = data.xmat[model.body(tb).id].reshape(3, 3)
            centres[i] = hb.tip_points[i] + cm.point_tip_radius * (r_tip.T @ pad(contacts[i]["normal"]))
    hb.bodies[:] = pristine
    xml = xml_text(centres)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    hand_dofs = np.array([model.jnt_dofadr[model.joint(n).id] for n in analysis.joint_names])
    obj_j = [model.joint(n).id for n in (("object_x", "object_y", "object_phi") if planar else ("object",))]
    if planar:
        object_qpos = np.array([model.jnt_qposadr[j] for j in obj_j])
        object_dofs = np.array([model.jnt_dofadr[j] for j in obj_j])
    else:
        a0 = model.jnt_qposadr[obj_j[0]]
        object_qpos = np.arange(a0, a0 + 7)
        object_dofs = np.arange(model.jnt_dofadr[obj_j[0]], model.jnt_dofadr[obj_j[0]] + 6)
    data.qpos[hand_qpos] = analysis.q
    mujoco.mj_forward(model, data)
    scene = Scene(
        xml=xml, model=model, planar=planar, hand_dofs=hand_dofs, hand_qpos=hand_qpos, object_qpos=object_qpos,
        object_dofs=object_dofs, object_qpos0=data.qpos[object_qpos].copy(),
        tip_geoms=[model.geom(f"tip{i}").id for i in range(len(radii))],
        object_geoms=[model.geom(n).id for n, _, _ in meshes], task_site=model.site("task").id, mu=mu,
        geometry=geometry, check={},
    )
    scene.check = model_check(scene, data, analysis, radii, cm)
    return scene


def full_mass_matrix(model: Any, data: Any) -> np.ndarray:
    m = np.zeros((model.nv, model.nv))
    try:  # MuJoCo 4: mj_fullM(m, d, dst)
        mujoco.mj_fullM(model, data, m)
    except TypeError:  # MuJoCo 3: mj_fullM(m, dst, qM)
        mujoco.mj_fullM(model, m, data.qM)
    return m


def model_check(scene: Scene, data: Any, analysis: "dynshape.Analysis", radii: List[float], cm: ContactModel) -> Dict[str, float]:
    """How far the MuJoCo scene is from dynshape's model at the analysed grasp: the hand's mass
    matrix (relative, max entry), the fingertip sphere centres and the task point (m), and the
    distance between each sphere and the object (m, negative: penetration)."""
    m = full_mass_matrix(scene.model, data)[np.ix_(scene.hand_dofs, scene.hand_dofs)]
    mh = analysis.hand_mass_matrix
    contacts = analysis.to_dict()["contacts"]
    centre_err = 0.0
    for i, g in enumerate(scene.tip_geoms):
        c = np.zeros(3)
        c[: len(contacts[i]["position"])] = contacts[i]["position"]
        n = np.zeros(3)
        n[: len(contacts[i]["normal"])] = contacts[i]["normal"]
        want = c + (radii[i] or cm.point_tip_radius) * n
        centre_err = max(centre_err, float(np.linalg.norm(data.geom_xpos[g] - want)))
    task = np.zeros(3)
    task[: len(analysis.task_point)] = analysis.task_point
    fromto = np.zeros(6)
    gap = [
        min(float(mujoco.mj_geomDistance(scene.model, data, g, o, 0.01, fromto)) for o in scene.object_geoms)
        for g in scene.tip_geoms
    ]
    return {
        "hand_mass_matrix_rel_error": float(np.abs(m - mh).max() / np.abs(mh).max()),
        "tip_centre_error_m": centre_err,
        "task_point_error_m": float(np.linalg.norm(data.site_xpos[scene.task_site] - task)),
        "max_contact_gap_m": float(max(gap)),
        "min_contact_gap_m": float(min(gap)),
    }


# --- holding the grasp and replaying the disturbances ---------------------------------------------

#: A contact's force is on its friction cone (it slides) when ``|f_t| >= SATURATED mu f_n``.
SATURATED = 0.999


@dataclass
class RunResult:
    """One run from the settled grasp: the task point's displacement at the horizon (m, hand
    frame: 2 components planar, 3 spatial) and, per finger, what its contact did."""

    displacement_m: np.ndarray
    #: Largest ``|f_t| / (mu f_n)`` seen (1: on the cone).
    max_cone_ratio: np.ndarray
    #: Steps with the force on the cone, and steps with no contact force (the sphere off the object).
    saturated_steps: np.ndarray
    broken_steps: np.ndarray
    #: Sliding distance of the fingertip on the object (the integral of the tangential relative
    #: velocity), m.
    slide_m: np.ndarray
    #: Smallest normal force, N.
    min_normal_n: np.ndarray

    @property
    def slipped(self) -> bool:
        return bool(self.saturated_steps.sum() > 0 or self.broken_steps.sum() > 0)

    @property
    def broke(self) -> bool:
        return bool(self.broken_steps.sum() > 0)


class Grip:
    """The scene held by the rest torques ``tau0`` (N m, ``Analysis.joint_names`` order)."""

    def __init__(self, scene: Scene, tau0: np.ndarray) -> None:
        self.scene = scene
        self.m = scene.model
        self.d = mujoco.MjData(self.m)
        self.tau0 = np.asarray(tau0, dtype=float)
        self.finger_of_geom = {g: i for i, g in enumerate(scene.tip_geoms)}
        self.sig = mujoco.mjtState.mjSTATE_INTEGRATION
        self.state = np.zeros(mujoco.mj_stateSize(self.m, self.sig))
        self.settled: Dict[str, Any] = {}

    def _nominal(self, q: np.ndarray) -> None:
        mujoco.mj_resetData(self.m, self.d)
        self.d.qpos[self.scene.hand_qpos] = q
        self.d.qpos[self.scene.object_qpos] = self.scene.object_qpos0
        mujoco.mj_forward(self.m, self.d)

    def contact_forces(self) -> np.ndarray:
        """The force of each fingertip on the object, hand frame, N, shape (fingers, 3)."""
        out = np.zeros((len(self.scene.tip_geoms), 3))
        f6 = np.zeros(6)
        for k in range(self.d.ncon):
            c = self.d.contact[k]
            g1, g2 = int(c.geom[0]), int(c.geom[1])
            finger = self.finger_of_geom.get(g1, self.finger_of_geom.get(g2))
            if finger is None:
                continue
            mujoco.mj_contactForce(self.m, self.d, k, f6)
            f = c.frame.reshape(3, 3).T @ f6[:3]  # on geom2, along the normal from geom1 to geom2
            out[finger] += f if g2 in self.scene.object_geoms else -f
        return out

    def settle(self, q: np.ndarray, duration_s: float, damping: float) -> Dict[str, Any]:
        """Press the fingers (joint angles ``q`` to start, rest torques, joint ``damping`` in
        N m s/rad) into the object held at its nominal pose for ``duration_s``; then remove the
        damping, zero every velocity and keep the state as the start of every run."""
        sc, m, d = self.scene, self.m, self.d
        self._nominal(q)
        saved = m.dof_damping.copy()
        m.dof_damping[sc.hand_dofs] = damping
        steps = int(round(duration_s / m.opt.timestep))
        history = []
        for k in range(steps):
            d.qfrc_applied[sc.hand_dofs] = self.tau0
            mujoco.mj_step(m, d)
            d.qpos[sc.object_qpos] = sc.object_qpos0
            d.qvel[sc.object_dofs] = 0.0
            if k >= steps - 2:
                mujoco.mj_forward(m, d)
                history.append(self.contact_forces())
        m.dof_damping[:] = saved
        d.qvel[:] = 0.0
        d.time = 0.0
        mujoco.mj_forward(m, d)
        mujoco.mj_getState(m, d, self.state, self.sig)
        # Penetration of each sphere (m) and the normal stiffness it implies (N/m).
        depth = np.zeros(len(sc.tip_geoms))
        for k in range(d.ncon):
            c = d.contact[k]
            finger = self.finger_of_geom.get(int(c.geom[0]), self.finger_of_geom.get(int(c.geom[1])))
            if finger is not None:
                depth[finger] = max(depth[finger], -float(c.dist))
        forces = self.contact_forces()
        self.settled = {
            "forces_n": forces,
            "change_last_step_n": float(np.abs(history[-1] - history[-2]).max()) if len(history) > 1 else float("nan"),
            "penetration_m": depth,
            "task_point_m": d.site_xpos[sc.task_site].copy(),
        }
        return self.settled

    def restore(self) -> None:
        mujoco.mj_setState(self.m, self.d, self.state, self.sig)
        mujoco.mj_forward(self.m, self.d)

    def run(self, torques: Optional[np.ndarray], steps: int) -> RunResult:
        """``steps`` steps from the settled state under ``tau0 + torques[k]`` (N m, one row per
        step; ``None``: the rest torques alone)."""
        sc, m, d = self.scene, self.m, self.d
        self.restore()
        p0 = d.site_xpos[sc.task_site].copy()
        nf = len(sc.tip_geoms)
        max_ratio, sat, broken = np.zeros(nf), np.zeros(nf, dtype=int), np.zeros(nf, dtype=int)
        slide, min_fn = np.zeros(nf), np.full(nf, np.inf)
        finger_of = np.full(m.ngeom, -1)
        finger_of[sc.tip_geoms] = np.arange(nf)
        dt = m.opt.timestep
        for k in range(steps):
            d.qfrc_applied[sc.hand_dofs] = self.tau0 if torques is None else self.tau0 + torques[k]
            mujoco.mj_step(m, d)
            # The contacts and forces of the state the step started from.
            fn_f = np.zeros(nf)
            if d.ncon:
                geom = d.contact.geom
                fing = np.maximum(finger_of[geom[:, 0]], finger_of[geom[:, 1]])
                adr = d.contact.efc_address
                fn = d.efc_force[adr]
                ft = np.hypot(d.efc_force[adr + 1], d.efc_force[adr + 2])
                vt = np.hypot(d.efc_vel[adr + 1], d.efc_vel[adr + 2])
                mu = d.contact.friction[:, 0]
                ratio = np.where(fn > 0, ft / np.maximum(mu * fn, 1e-300), 0.0)
                for j in range(len(fing)):
                    i = fing[j]
                    if i < 0 or adr[j] < 0:
                        continue
                    fn_f[i] += fn[j]
                    max_ratio[i] = max(max_ratio[i], ratio[j])
                    if ratio[j] >= SATURATED:
                        sat[i] += 1
                    slide[i] += vt[j] * dt
            broken += fn_f <= 0.0
            min_fn = np.minimum(min_fn, fn_f)
        disp = d.site_xpos[sc.task_site] - p0
        return RunResult(
            displacement_m=disp[:2].copy() if sc.planar else disp.copy(), max_cone_ratio=max_ratio,
            saturated_steps=sat, broken_steps=broken, slide_m=slide, min_normal_n=min_fn,
        )


# --- dynshape's side: the analysis, its prediction, its Monte Carlo and the runs' torques --------


def read_csv(path: Path) -> Tuple[List[str], np.ndarray]:
    """A CSV of ``simulate(write_runs=...)``: ``#`` comments, a header, rows of numbers."""
    lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln and not ln.startswith("#")]
    return lines[0].split(","), np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])


@dataclass
class Case:
    """One grasp on dynshape's side."""

    scenario_name: str
    label: str
    scenario: Any
    analysis: Any
    matrices: Any
    simulation: Any
    #: The runs' disturbance series: per run, the piece start times (s) and torques (N m).
    series: List[Tuple[np.ndarray, np.ndarray]]
    #: dynshape's own nonlinear final displacement of the task point per run, m.
    rigid_displacements: np.ndarray
    #: The precision subspace, orthonormal rows in output coordinates.
    precision_basis: np.ndarray
    horizon_s: float


def dynshape_case(scenario: Any, name: str, label: str, runs: int, seed: int, runs_dir: Path) -> Case:
    a = scenario.analyze()
    if not a.feasible:
        raise ValueError(f"{name} ({label}): the grasp is infeasible: {[r.message for r in a.reasons]}")
    sim = scenario.simulate(runs=runs, seed=seed, write_runs=runs_dir)
    index = json.loads(sim.runs_index.read_text(encoding="utf-8"))
    if index["joint_names"] != a.joint_names:
        raise ValueError("the runs' joint order is not the analysis' joint order")
    series, rigid = [], []
    dim = len(a.task_point)
    for entry in index["runs"]:
        _, rows = read_csv(runs_dir / entry["disturbance_csv"])
        series.append((rows[:, 0], rows[:, 1:]))
        _, traj = read_csv(runs_dir / entry["trajectory_csv"])
        rigid.append(traj[-1, 1:1 + dim] - traj[0, 1:1 + dim])
    basis = np.atleast_2d(np.asarray(a.to_dict()["precision_subspace"], dtype=float))
    return Case(name, label, scenario, a, scenario.matrices(), sim, series, np.array(rigid), basis, float(index["horizon_s"]))


def step_torques(times: np.ndarray, torques: np.ndarray, dt: float, steps: int) -> np.ndarray:
    """The zero-order hold of a series at each step's start (a piece starting between two steps
    takes effect from the next step, as in dynshape)."""
    t = np.arange(steps) * dt
    k = np.searchsorted(times, t + 1e-9 * dt, side="right") - 1
    return torques[np.clip(k, 0, len(times) - 1)]


def replay(grip: Grip, case: Case, scale: float, runs: Optional[int] = None) -> List[RunResult]:
    """Every run's disturbance, times ``scale`` (on the torques), from the settled grasp."""
    dt = grip.m.opt.timestep
    steps = int(round(case.horizon_s / dt))
    return [grip.run(scale * step_torques(t, tq, dt, steps), steps) for t, tq in case.series[: runs or len(case.series)]]


# --- statistics -----------------------------------------------------------------------------------


def scatter(cov: np.ndarray, basis: np.ndarray) -> Dict[str, Any]:
    """A covariance (m^2) described: principal standard deviations (descending, m) and axes, the
    spread in the precision subspace (RMS error there, m) and across it, and their ratio."""
    cov = np.asarray(cov, dtype=float)
    lam, vec = np.linalg.eigh(cov)
    order = np.argsort(lam)[::-1]
    lam, vec = np.maximum(lam[order], 0.0), vec[:, order]
    pc = basis @ cov @ basis.T
    along = math.sqrt(max(float(np.trace(pc)), 0.0))
    across = math.sqrt(max(float(np.trace(cov) - np.trace(pc)), 0.0))
    return {
        "covariance_m2": cov.tolist(),
        "principal_std_m": np.sqrt(lam).tolist(),
        "principal_axes": [(v if v[np.argmax(np.abs(v))] > 0 else -v).tolist() for v in vec.T],
        "precision_rms_m": along,
        "across_rms_m": across,
        "precision_share": along / max(math.hypot(along, across), 1e-300),
    }


def axis_angle_deg(a: Sequence[float], b: Sequence[float]) -> float:
    """The angle between two lines (deg)."""
    c = abs(float(np.dot(a, b))) / (np.linalg.norm(a) * np.linalg.norm(b))
    return math.degrees(math.acos(min(1.0, c)))


def versus(cov: np.ndarray, reference: np.ndarray) -> Dict[str, float]:
    """``cov`` against ``reference``: the ratio of the variances along each of the reference's
    principal axes (max and min), of the traces, and the angle between the major axes (deg)."""
    lam, vec = np.linalg.eigh(reference)
    ratios = [float(v @ cov @ v / lv) for lv, v in zip(lam, vec.T) if lv > 0]
    major = lambda c: np.linalg.eigh(c)[1][:, -1]  # noqa: E731
    return {
        "trace_ratio": float(np.trace(cov) / np.trace(reference)),
        "max_axis_variance_ratio": max(ratios),
        "min_axis_variance_ratio": min(ratios),
        "major_axis_angle_deg": axis_angle_deg(major(cov), major(reference)),
    }


def run_by_run(mj: np.ndarray, rigid: np.ndarray) -> float:
    """RMS of the run-by-run difference between MuJoCo's and dynshape's final displacements,
    relative to the RMS of dynshape's."""
    return float(np.sqrt(((mj - rigid) ** 2).sum(1).mean() / (rigid**2).sum(1).mean()))


def slip_summary(results: List[RunResult], steps: int) -> Dict[str, Any]:
    """What the contacts did over ``results`` (runs of ``steps`` steps each): runs with a contact
    on its friction cone or broken, the largest cone ratio, the mean share of a run's steps on
    the cone or broken (the worst finger), sliding distances (m) and the least normal force (N)."""
    return {
        "runs": len(results),
        "runs_on_cone": sum(1 for r in results if r.saturated_steps.sum() > 0),
        "runs_broken": sum(1 for r in results if r.broke),
        "max_cone_ratio": float(max(r.max_cone_ratio.max() for r in results)),
        "share_of_steps_on_cone": float(np.mean([r.saturated_steps.max() for r in results]) / steps),
        "share_of_steps_broken": float(np.mean([r.broken_steps.max() for r in results]) / steps),
        "mean_slide_m": float(np.mean([r.slide_m.max() for r in results])),
        "max_slide_m": float(max(r.slide_m.max() for r in results)),
        "min_normal_force_n": float(min(r.min_normal_n.min() for r in results)),
    }


# --- the experiment -------------------------------------------------------------------------------


@dataclass
class Settings:
    """What to run (``--quick`` shrinks it)."""

    scenarios: Tuple[str, ...] = ("trifinger_peg", "peg")
    #: Monte Carlo runs per grasp (dynshape's and MuJoCo's: the same disturbances), and their seed.
    runs: int = 50
    seed: int = 1
    #: The horizon, s (``None``: the scenario's, 10 ms for the built-ins).
    horizon_s: Optional[float] = None
    #: The disturbance's scale (on the torques) at which rigid and soft contacts are compared in
    #: the linear range; results are given per unit scale (covariances divided by its square).
    small_scale: float = 0.1
    #: The scales of the slip sweep, and the runs at each.
    sweep: Tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 2.0, 5.0)
    sweep_runs: int = 16
    #: The 3-D planner's budget (``None``: the scenario's) and refinement starts.
    plan_budget: Optional[int] = None
    plan_refine: Optional[int] = None
    #: How long the fingers press into the object held still before it is released, s (at least
    #: 30 contact time constants).
    settle_s: float = 0.02
    #: The drift the hold may show over the horizon without disturbance, as a share of the
    #: smallest principal standard deviation predicted for the scenario's disturbance.
    hold_tolerance: float = 0.01
    #: Repeat the nominal grasps' comparison under other contact settings.
    sensitivity: bool = True
    contact: ContactModel = field(default_factory=ContactModel)


QUICK = dict(
    runs=8, horizon_s=0.005, sweep=(0.1, 1.0, 5.0), sweep_runs=4, plan_budget=5000, plan_refine=1, sensitivity=False
)

#: The contact settings ``--sensitivity`` compares with the default, each changing one thing.
SENSITIVITY = {
    "timestep 5e-6 s": dict(timestep=5e-6),
    "RK4 integrator": dict(integrator="RK4"),
    "solref time constant 2e-4 s": dict(timeconst=2e-4),
    "solref time constant 1e-3 s": dict(timeconst=1e-3),
    "solref time constant 1e-2 s": dict(timeconst=1e-2),
    "impratio 1": dict(impratio=1.0),
    "noslip 20 iterations": dict(noslip_iterations=20),
    "point tips of radius 2 mm": dict(point_tip_radius=0.002),
}


def grasps(name: str, st: Settings) -> List[Tuple[str, Any, Dict[str, Any]]]:
    """The nominal grasp of built-in ``name`` and the planned best, each a scenario, with what
    the planner reported."""
    base = dynshape.Scenario.builtin(name)
    if st.horizon_s is not None:
        base = base.with_overrides({"disturbance.horizon_s": st.horizon_s})
    planar = base.to_dict()["dimension"] == "planar"
    plan = base.plan(budget=None if planar else st.plan_budget, refine=None if planar else st.plan_refine)
    if plan.best is None:
        raise ValueError(f"{name}: the planner found no grasp")
    info = {
        "condition_number": plan.best.condition_number,
        "angle_deg": plan.best.angle_deg,
        "overrides": plan.best.overrides,
        "refined": plan.best_is_refined,
        "budget": None if planar else st.plan_budget,
    }
    return [("nominal", base, {}), ("planned", plan.scenario_of(plan.best), info)]


def settle_time(st: Settings, cm: ContactModel) -> float:
    return max(st.settle_s, 30 * cm.timeconst)


def compare(case: Case, st: Settings, cm: ContactModel, sweep: bool, out: Optional[Path]) -> Dict[str, Any]:
    """The MuJoCo side of one grasp under the contact settings ``cm``."""
    a, sim = case.analysis, case.simulation
    scene = build_scene(case.scenario, a, case.matrices, cm)
    if out is not None:
        (out / f"{case.scenario_name}_{case.label}.xml").write_text(scene.xml, encoding="utf-8")
    grip = Grip(scene, np.concatenate(a.joint_torques))
    settled = grip.settle(a.q, settle_time(st, cm), 0.0)
    steps = int(round(case.horizon_s / cm.timestep))
    basis = case.precision_basis
    pred = np.asarray(a.predicted_covariance)
    hold = grip.run(None, steps)
    drift = float(np.linalg.norm(hold.displacement_m))
    tol = st.hold_tolerance * float(np.sqrt(np.linalg.eigvalsh(pred).min()))
    rest = np.zeros((len(a.contact_forces), 3))
    rest[:, : a.contact_forces.shape[1]] = a.contact_forces
    normals = np.linalg.norm(rest, axis=1)
    res = {
        "mujoco_scene": {
            "geometry": scene.geometry,
            "model_check": scene.check,
            "settle_s": settle_time(st, cm),
            "settled_force_error_n": float(np.abs(settled["forces_n"] - rest).max()),
            "settled_force_rel_error": float(np.abs(settled["forces_n"] - rest).max() / normals.max()),
            "penetration_m": settled["penetration_m"].tolist(),
            "settled_touching": bool(np.all(settled["penetration_m"] > 0)),
            # Normal stiffness of each contact at the settled grip: its force over its penetration
            # (None: the sphere does not touch the object after the settle).
            "contact_stiffness_n_per_m": [float(f / x) if x > 0 else None for f, x in zip(normals, settled["penetration_m"])],
        },
        "hold": {
            "drift_m": drift,
            "tolerance_m": tol,
            "holds": bool(drift <= tol and not hold.slipped and np.all(settled["penetration_m"] > 0)),
            "contacts": slip_summary([hold], steps),
        },
    }
    small = replay(grip, case, st.small_scale)
    e_small = np.array([r.displacement_m for r in small]) / st.small_scale
    full = replay(grip, case, 1.0)
    e_full = np.array([r.displacement_m for r in full])
    mc_cov = np.asarray(sim.sample_covariance)
    pred_if = next(
        (np.asarray(p["predicted"]["covariance_m2"]) for p in sim.statistics["predictions"] if p["stiffness_model"] == "with_internal_force"),
        pred,
    )
    for key, e, results in (("small", e_small, small), ("paper", e_full, full)):
        cov = np.cov(e.T, ddof=1)
        res[f"mujoco_{key}"] = {
            "scale": st.small_scale if key == "small" else 1.0,
            "scatter": scatter(cov, basis),
            "vs_prediction": versus(cov, pred),
            "vs_prediction_with_internal_force": versus(cov, pred_if),
            "vs_dynshape_monte_carlo": versus(cov, mc_cov),
            "run_by_run_difference": run_by_run(e, case.rigid_displacements),
            "contacts": slip_summary(results, steps),
            "displacements_m": e.tolist(),
        }
    if sweep:
        var = float(case.scenario.to_dict()["disturbance"]["variance"])
        rows = []
        for s in st.sweep:
            r = replay(grip, case, s, st.sweep_runs)
            e = np.array([x.displacement_m for x in r]) / s
            rigid = case.scenario.with_overrides({"disturbance.variance": var * s * s}).simulate(runs=st.sweep_runs, seed=st.seed)
            rigid_events = [ev for ev in rigid.statistics["friction_events"] if ev["events"]]
            rows.append({
                "scale": s,
                "torque_std_n_m": s * math.sqrt(var),
                "mujoco": slip_summary(r, steps),
                "mujoco_trace_ratio_to_prediction": float(np.trace(np.cov(e.T, ddof=1)) / np.trace(pred)) if len(r) > 1 else None,
                "run_by_run_difference": run_by_run(e, case.rigid_displacements[: len(r)]),
                "rigid_runs_with_slip_or_separation": len(rigid_events),
                "rigid_runs": st.sweep_runs,
            })
        res["sweep"] = rows
        res["slip_onset"] = onset(rows)
    return res


def onset(rows: List[Dict[str, Any]]) -> Dict[str, Any]:
    """Where slip starts, from a sweep: the smallest scale at which some run (and at which half
    the runs) had a contact on its friction cone or broken, in MuJoCo, and the smallest at which
    dynshape's rigid model reported a slip or separation in some run; with the scale below it."""

    def first(pred: Any) -> Dict[str, Optional[float]]:
        for i, r in enumerate(rows):
            if pred(r):
                return {"scale": r["scale"], "torque_std_n_m": r["torque_std_n_m"], "last_scale_without": rows[i - 1]["scale"] if i else None}
        return {"scale": None, "torque_std_n_m": None, "last_scale_without": rows[-1]["scale"] if rows else None}

    slipped = lambda r: max(r["mujoco"]["runs_on_cone"], r["mujoco"]["runs_broken"])  # noqa: E731
    return {
        "mujoco_any_run": first(lambda r: slipped(r) > 0),
        "mujoco_half_the_runs": first(lambda r: 2 * slipped(r) >= r["mujoco"]["runs"]),
        "mujoco_contact_broken_any_run": first(lambda r: r["mujoco"]["runs_broken"] > 0),
        "rigid_model_any_run": first(lambda r: r["rigid_runs_with_slip_or_separation"] > 0),
    }


def dynshape_side(case: Case) -> Dict[str, Any]:
    a, sim = case.analysis, case.simulation
    basis = case.precision_basis
    preds = sim.statistics["predictions"]
    out = {
        "condition_number": a.condition_number,
        "precision_angle_deg": a.to_dict()["precision_subspace_angle_deg"],
        "precision_subspace": basis.tolist(),
        "prediction": scatter(np.asarray(a.predicted_covariance), basis),
        "monte_carlo": scatter(np.asarray(sim.sample_covariance), basis),
        "monte_carlo_vs_prediction": versus(np.asarray(sim.sample_covariance), np.asarray(a.predicted_covariance)),
        "monte_carlo_agrees": {p["stiffness_model"]: bool(p["agrees"]) for p in preds},
        "runs": sim.completed_runs,
        "rigid_runs_with_slip_or_separation": sum(1 for ev in sim.statistics["friction_events"] if ev["events"]),
    }
    for p in preds:
        if p["stiffness_model"] == "with_internal_force":
            out["prediction_with_internal_force"] = scatter(np.asarray(p["predicted"]["covariance_m2"]), basis)
    return out


def run(st: Settings, out: Path, log: Any = print) -> Dict[str, Any]:
    """The whole comparison; writes ``summary.json`` (and the figure, the scenes) into ``out``."""
    if mujoco is None:
        raise SystemExit("this example needs MuJoCo: pip install mujoco (or pip install \\\"./python[mujoco]\\\")")
    out.mkdir(parents=True, exist_ok=True)
    cm = st.contact
    summary: Dict[str, Any] = {
        "dynshape_version": dynshape.__version__,
        "mujoco_version": mujoco.__version__,
        "settings": {k: v for k, v in asdict(st).items() if k != "contact"},
        "contact_model": asdict(cm),
        "scenarios": {},
    }
    for name in st.scenarios:
        t0 = time.perf_counter()
        entry: Dict[str, Any] = {"grasps": {}}
        cases = []
        for label, scenario, info in grasps(name, st):
            case = dynshape_case(scenario, name, label, st.runs, st.seed, out / "runs" / f"{name}_{label}")
            cases.append(case)
            g = {"plan": info} if info else {}
            g["dynshape"] = dynshape_side(case)
            g.update(compare(case, st, cm, True, out))
            entry["grasps"][label] = g
            log(f"{name} {label}: done")
        nom, pl = entry["grasps"]["nominal"], entry["grasps"]["planned"]
        gain = lambda f: f(nom) / f(pl)  # noqa: E731
        entry["planned_vs_nominal"] = {
            "precision_rms_ratio": {
                "prediction": gain(lambda g: g["dynshape"]["prediction"]["precision_rms_m"]),
                "dynshape_monte_carlo": gain(lambda g: g["dynshape"]["monte_carlo"]["precision_rms_m"]),
                "mujoco_small": gain(lambda g: g["mujoco_small"]["scatter"]["precision_rms_m"]),
                "mujoco_paper": gain(lambda g: g["mujoco_paper"]["scatter"]["precision_rms_m"]),
            },
            "precision_share": {
                label: {
                    "prediction": g["dynshape"]["prediction"]["precision_share"],
                    "mujoco_small": g["mujoco_small"]["scatter"]["precision_share"],
                    "mujoco_paper": g["mujoco_paper"]["scatter"]["precision_share"],
                }
                for label, g in entry["grasps"].items()
            },
        }
        if st.sensitivity:
            sens = {}
            for label, change in SENSITIVITY.items():
                c2 = replace(cm, **change)
                if change.get("point_tip_radius") is not None and not any(
                    (f.get("tip_radius") or 0.0) == 0.0 for f in cases[0].scenario.to_dict()["hand"]["fingers"]
                ):
                    continue
                r = compare(cases[0], st, c2, False, None)
                sens[label] = {
                    "settled_touching": r["mujoco_scene"]["settled_touching"],
                    "holds": r["hold"]["holds"],
                    "hold_drift_m": r["hold"]["drift_m"],
                    "contact_stiffness_n_per_m": r["mujoco_scene"]["contact_stiffness_n_per_m"],
                    "small": {k: r["mujoco_small"][k] for k in ("vs_prediction", "run_by_run_difference")},
                    "paper": {k: r["mujoco_paper"][k] for k in ("vs_prediction", "run_by_run_difference", "contacts")},
                }
                log(f"{name} sensitivity: {label}")
            entry["sensitivity_nominal"] = sens
        entry["elapsed_s"] = time.perf_counter() - t0
        summary["scenarios"][name] = entry
    check_finite(summary)
    (out / "summary.json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    return summary


def check_finite(v: Any, where: str = "summary") -> None:
    """Refuse a NaN or an infinity anywhere in the summary (``None`` marks what is absent)."""
    if isinstance(v, dict):
        for k, x in v.items():
            check_finite(x, f"{where}.{k}")
    elif isinstance(v, (list, tuple)):
        for i, x in enumerate(v):
            check_finite(x, f"{where}[{i}]")
    elif isinstance(v, float) and not math.isfinite(v):
        raise ValueError(f"{where} is {v}: not a finite number")


# --- output ---------------------------------------------------------------------------------------


def table(summary: Dict[str, Any]) -> str:
    """The short table: per scenario and grasp, the spread in the precision axis or plane (RMS,
    micrometres, per unit disturbance scale) predicted, by dynshape's Monte Carlo and in MuJoCo,
    the run-by-run difference, the hold's drift and where slip starts."""
    um = lambda v: f"{v * 1e6:8.3f}"  # noqa: E731
    lines = [
        "scenario        grasp       c      precision RMS [um]: predicted  dynshape-MC  MuJoCo(x0.1)  MuJoCo(x1)"
        "   run-by-run(x0.1, x1)   hold drift [um]   slip from scale (MuJoCo, rigid)"
    ]
    for name, e in summary["scenarios"].items():
        for label, g in e["grasps"].items():
            ds = g["dynshape"]
            so = g["slip_onset"]
            lines.append(
                f"{name:15s} {label:9s} {ds['condition_number']:6.3f}                    {um(ds['prediction']['precision_rms_m'])}"
                f"   {um(ds['monte_carlo']['precision_rms_m'])}      {um(g['mujoco_small']['scatter']['precision_rms_m'])}"
                f"    {um(g['mujoco_paper']['scatter']['precision_rms_m'])}"
                f"       {g['mujoco_small']['run_by_run_difference']:6.3f}, {g['mujoco_paper']['run_by_run_difference']:6.3f}"
                f"        {g['hold']['drift_m'] * 1e6:9.2e}        {so['mujoco_any_run']['scale']}, {so['rigid_model_any_run']['scale']}"
            )
        r = e["planned_vs_nominal"]["precision_rms_ratio"]
        lines.append(
            f"{'':15s} planned more precise by (nominal / planned RMS): predicted {r['prediction']:.3f}, dynshape-MC "
            f"{r['dynshape_monte_carlo']:.3f}, MuJoCo x0.1 {r['mujoco_small']:.3f}, MuJoCo x1 {r['mujoco_paper']:.3f}"
        )
    return "\n".join(lines)


def figure(summary: Dict[str, Any], path: Path) -> Optional[Path]:
    """Per scenario and grasp, the task point's final errors in the precision axis or plane (or
    the plane of the two largest spreads) from MuJoCo (paper scale) with the predicted 2-sigma
    ellipse; and the slip sweep. Needs matplotlib (``None`` without)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    names = list(summary["scenarios"])
    fig, axes = plt.subplots(len(names), 3, figsize=(14, 4.3 * len(names)), squeeze=False)
    for row, name in enumerate(names):
        e = summary["scenarios"][name]
        for col, label in enumerate(("nominal", "planned")):
            ax = axes[row][col]
            g = e["grasps"][label]
            basis = np.asarray(g["dynshape"]["precision_subspace"])
            pred = np.asarray(g["dynshape"]["prediction"]["covariance_m2"])
            if basis.shape[0] == 1:  # an axis: the axis and its normal in the output plane
                b = basis[0]
                frame = np.array([b, [-b[1], b[0]]]) if len(b) == 2 else np.array([b, np.linalg.svd(np.eye(3) - np.outer(b, b))[0][:, 0]])
                names_ax = ("along the precision axis [um]", "across it [um]")
            else:
                frame = basis[:2]
                names_ax = ("precision plane, first axis [um]", "second axis [um]")
            for key, colour, mark in (("mujoco_paper", "tab:red", "o"), ("mujoco_small", "tab:blue", "x")):
                pts = np.asarray(g[key]["displacements_m"]) @ frame.T * 1e6
                ax.plot(pts[:, 0], pts[:, 1], mark, color=colour, ms=4, alpha=0.7,
                        label=f"MuJoCo, scale {g[key]['scale']:g} (per unit scale)")
            c2 = frame @ pred @ frame.T * 1e12
            lam, vec = np.linalg.eigh(c2)
            t = np.linspace(0, 2 * np.pi, 200)
            ell = vec @ (2 * np.sqrt(np.maximum(lam, 0))[:, None] * np.array([np.cos(t), np.sin(t)]))
            ax.plot(ell[0], ell[1], "k-", lw=1.2, label="predicted 2-sigma")
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel(names_ax[0])
            ax.set_ylabel(names_ax[1])
            ax.set_title(f"{name}, {label} (c = {g['dynshape']['condition_number']:.3f})")
            ax.legend(fontsize=7)
        ax = axes[row][2]
        for label, style in (("nominal", "-"), ("planned", "--")):
            sw = e["grasps"][label]["sweep"]
            s = [r["scale"] for r in sw]
            ax.semilogx(s, [r["mujoco"]["share_of_steps_broken"] for r in sw], "r" + style, label=f"{label}: steps broken (MuJoCo)")
            ax.semilogx(s, [r["mujoco"]["share_of_steps_on_cone"] for r in sw], "b" + style, label=f"{label}: steps on the cone (MuJoCo)")
            ax.semilogx(s, [r["rigid_runs_with_slip_or_separation"] / r["rigid_runs"] for r in sw], "k" + style,
                        label=f"{label}: runs slipping (rigid model)")
        ax.set_xlabel("disturbance scale (on the torques)")
        ax.set_ylabel("share")
        ax.set_title(f"{name}: where the contacts slip")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: Optional[Sequence[str]] = None) -> Dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="out/real-contacts", help="output folder (default out/real-contacts)")
    p.add_argument("--quick", action="store_true", help="few runs, a 5 ms horizon, a small 3-D planning budget, no sensitivity study")
    p.add_argument("--scenarios", nargs="+", default=None, help="built-ins to compare (default trifinger_peg peg)")
    p.add_argument("--runs", type=int, default=None, help="Monte Carlo runs per grasp (default 50; --quick 8)")
    p.add_argument("--seed", type=int, default=None, help="seed of the disturbances (default 1)")
    p.add_argument("--no-sensitivity", action="store_true", help="skip the contact-settings sensitivity study")
    p.add_argument("--timestep", type=float, default=None, help="MuJoCo's step, s (default 1e-5)")
    p.add_argument("--timeconst", type=float, default=None, help="solref time constant, s (default 1e-4)")
    p.add_argument("--point-tip-radius", type=float, default=None, help="sphere for a point fingertip, m (default 5e-4)")
    p.add_argument("--planar-depth", type=float, default=None, help="thickness of an extruded planar object, m (default 0.02)")
    args = p.parse_args(argv)
    st = Settings(**QUICK) if args.quick else Settings()
    changes: Dict[str, Any] = {}
    if args.scenarios:
        changes["scenarios"] = tuple(args.scenarios)
    if args.runs is not None:
        changes["runs"] = args.runs
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.no_sensitivity:
        changes["sensitivity"] = False
    given = (("timestep", args.timestep), ("timeconst", args.timeconst), ("point_tip_radius", args.point_tip_radius),
             ("planar_depth", args.planar_depth))
    cm = {k: v for k, v in given if v is not None}
    st = replace(st, contact=replace(st.contact, **cm), **changes)
    out = Path(args.out)
    summary = run(st, out, log=lambda m: print(m, file=sys.stderr))
    fig = figure(summary, out / "scatter.png")
    print(table(summary))
    print(f"wrote {out / 'summary.json'}" + (f" and {fig}" if fig else " (no figure: matplotlib is not installed)"))
    return summary


if __name__ == "__main__":
    main()
