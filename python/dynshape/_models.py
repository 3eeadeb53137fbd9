"""Hands from other libraries' models, as URDF text the library reads: a ``pinocchio.Model``
(its arrays read duck-typed, so that neither Pinocchio nor any other package is needed here).

The URDF keeps what the analysis uses: the kinematic tree (joint placements, axes, limits), the
links' inertias and the frames the scenario names (the root link, the fingertip links). A
Pinocchio model has merged every fixed link into the moving body it hangs on, so the inertia of
each body is written on the body's own link and the fixed links (fingertips, holders) are
written massless at their placements: the mass matrix is the same. Visual and collision
geometry is not in the model and is not written."""

from __future__ import annotations

import math
from typing import Any, List, Optional, Tuple

import numpy as np

#: The mass written for a link that carries none (a fixed link whose inertia Pinocchio merged
#: into the body it hangs on), kg: an explicit zero, so that no default mass is given to it.
_MASSLESS_KG = 0.0


def _se3(p: Any) -> np.ndarray:
    """A 4x4 homogeneous matrix of a Pinocchio ``SE3`` (``rotation``, ``translation``)."""
    t = np.eye(4)
    t[:3, :3] = np.asarray(p.rotation, dtype=np.float64)
    t[:3, 3] = np.asarray(p.translation, dtype=np.float64).ravel()
    return t


def _rpy(r: np.ndarray) -> Tuple[float, float, float]:
    """URDF roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix, rad."""
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    if abs(r[2, 0]) < 1.0 - 1e-12:
        return math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])
    return math.atan2(-r[1, 2], r[1, 1]), pitch, 0.0


def _origin(t: np.ndarray) -> str:
    x, y, z = (repr(float(v)) for v in t[:3, 3])
    r, p, w = (repr(v) for v in _rpy(t[:3, :3]))
    return f'<origin xyz="{x} {y} {z}" rpy="{r} {p} {w}"/>'


def _inertial(mass: float, com: np.ndarray, inertia: np.ndarray) -> str:
    i = np.asarray(inertia, dtype=np.float64).tolist()
    c = " ".join(repr(float(v)) for v in com)
    return (
        f'<inertial><origin xyz="{c}" rpy="0 0 0"/><mass value="{float(mass)!r}"/>'
        f'<inertia ixx="{i[0][0]!r}" ixy="{i[0][1]!r}" ixz="{i[0][2]!r}" iyy="{i[1][1]!r}" iyz="{i[1][2]!r}" '
        f'izz="{i[2][2]!r}"/></inertial>'
    )


def _axis(joint: Any) -> np.ndarray:
    name = joint.shortname()
    for suffix, axis in (("RX", (1.0, 0.0, 0.0)), ("RY", (0.0, 1.0, 0.0)), ("RZ", (0.0, 0.0, 1.0))):
        if name == f"JointModel{suffix}":
            return np.array(axis)
    if name == "JointModelRevoluteUnaligned":
        inner = joint.extract() if hasattr(joint, "extract") else joint
        return np.asarray(inner.axis, dtype=np.float64).ravel()
    raise ValueError(
        f"joint type {name}: a hand from a Pinocchio model takes revolute joints (RX, RY, RZ, unaligned); "
        "write the hand as a URDF instead"
    )


def _is_body(frame: Any) -> bool:
    return str(frame.type).rsplit(".", 1)[-1] == "BODY"


def _parent_joint(frame: Any) -> int:
    return int(frame.parentJoint if hasattr(frame, "parentJoint") else frame.parent)


def urdf_from_pinocchio(model: Any, name: Optional[str] = None) -> str:
    """URDF text of the kinematic tree and inertias of a ``pinocchio.Model`` (see the module's
    docstring); the links are named by the model's body frames, so that a scenario names its
    ``root_link`` and ``tip_link`` as in the URDF the model came from."""
    frames = list(model.frames)
    bodies = [f for f in frames if _is_body(f)]
    child_of: dict = {}
    for f in bodies:
        child_of.setdefault(_parent_joint(f), f)
    if 0 not in child_of:
        raise ValueError("the Pinocchio model has no body frame on its universe joint (no root link)")
    placement = {f.name: _se3(f.placement) for f in bodies}
    lines: List[str] = [f'<robot name="{name or getattr(model, "name", "") or "hand"}">']
    for f in bodies:
        j = _parent_joint(f)
        if f is child_of.get(j) and j > 0:
            inertia = model.inertias[j]
            com = np.asarray(inertia.lever, dtype=np.float64).ravel()
            lines.append(f'<link name="{f.name}">{_inertial(inertia.mass, com, np.asarray(inertia.inertia))}</link>')
        else:
            lines.append(f'<link name="{f.name}">{_inertial(_MASSLESS_KG, np.zeros(3), np.zeros((3, 3)))}</link>')
    for j in range(1, model.njoints):
        if j not in child_of:
            raise ValueError(f"joint {model.names[j]} of the Pinocchio model has no body frame")
        child = child_of[j]
        if not np.allclose(placement[child.name], np.eye(4), atol=0):
            raise ValueError(f"the body frame {child.name} is not at its joint's frame")
        parent = child_of[int(model.parents[j])]
        origin = np.linalg.inv(placement[parent.name]) @ _se3(model.jointPlacements[j])
        iq = int(model.idx_qs[j])
        lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
        effort = float(model.effortLimit[int(model.idx_vs[j])])
        velocity = float(model.velocityLimit[int(model.idx_vs[j])])
        ax = " ".join(repr(float(v)) for v in _axis(model.joints[j]))
        lines.append(
            f'<joint name="{model.names[j]}" type="revolute"><parent link="{parent.name}"/>'
            f'<child link="{child.name}"/>{_origin(origin)}<axis xyz="{ax}"/>'
            f'<limit lower="{lo!r}" upper="{hi!r}" effort="{effort!r}" velocity="{velocity!r}"/></joint>'
        )
    for f in bodies:
        j = _parent_joint(f)
        owner = child_of[j]
        if f is owner:
            continue
        origin = np.linalg.inv(placement[owner.name]) @ placement[f.name]
        lines.append(
            f'<joint name="{f.name}_fixed" type="fixed"><parent link="{owner.name}"/><child link="{f.name}"/>'
            f"{_origin(origin)}</joint>"
        )
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def is_pinocchio_model(value: Any) -> bool:
    """Whether ``value`` looks like a ``pinocchio.Model`` (its arrays, not its type)."""
    return all(hasattr(value, a) for a in ("jointPlacements", "inertias", "frames", "njoints", "parents"))


def _quat_matrix(q: Any) -> np.ndarray:
    """The rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in np.asarray(q, dtype=np.float64).ravel() / np.linalg.norm(q))
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def is_mujoco_model(value: Any) -> bool:
    """Whether ``value`` looks like a ``mujoco.MjModel`` (its arrays, not its type)."""
    return all(hasattr(value, a) for a in ("body_parentid", "body_pos", "body_quat", "jnt_axis", "nbody"))


#: MuJoCo's `mjJNT_HINGE`.
_MJ_HINGE = 3


def urdf_from_mujoco(model: Any, name: str = "hand") -> str:
    """URDF text of the kinematic tree and inertias of a ``mujoco.MjModel``: one link per body
    (named as the body), a revolute joint for a body with one hinge (its axis, range and name) and
    a fixed joint for a body without joints; each body's mass, centre of mass and inertia
    (``body_ipos``, ``body_iquat``, ``body_inertia``). The world body is the URDF's root link
    ``world``. Other joint types, several joints on one body and hinges off the body's origin
    are refused (write the hand as MJCF or URDF instead)."""

    def body_name(i: int) -> str:
        return str(model.body(i).name) or f"body_{i}"

    lines: List[str] = [f'<robot name="{name}">', '<link name="world"/>']
    for b in range(1, int(model.nbody)):
        com = np.asarray(model.body_ipos[b], dtype=np.float64)
        r = _quat_matrix(model.body_iquat[b])
        inertia = r @ np.diag(np.asarray(model.body_inertia[b], dtype=np.float64)) @ r.T
        lines.append(f'<link name="{body_name(b)}">{_inertial(float(model.body_mass[b]), com, inertia)}</link>')
    for b in range(1, int(model.nbody)):
        parent = int(model.body_parentid[b])
        t = np.eye(4)
        t[:3, :3] = _quat_matrix(model.body_quat[b])
        t[:3, 3] = np.asarray(model.body_pos[b], dtype=np.float64)
        link = f'<parent link="{"world" if parent == 0 else body_name(parent)}"/><child link="{body_name(b)}"/>'
        n = int(model.body_jntnum[b])
        if n == 0:
            lines.append(f'<joint name="{body_name(b)}_fixed" type="fixed">{link}{_origin(t)}</joint>')
            continue
        j = int(model.body_jntadr[b])
        if n > 1 or int(model.jnt_type[j]) != _MJ_HINGE or np.any(np.asarray(model.jnt_pos[j]) != 0):
            raise ValueError(
                f"body {body_name(b)}: a hand from a MuJoCo model takes one hinge per body at the body's origin; "
                "give the hand as MJCF ([hand] mjcf) instead"
            )
        ax = " ".join(repr(float(v)) for v in np.asarray(model.jnt_axis[j], dtype=np.float64))
        if bool(model.jnt_limited[j]):
            lo, hi = (float(v) for v in model.jnt_range[j])
        else:
            lo, hi = -math.pi, math.pi
        lines.append(
            f'<joint name="{model.jnt(j).name}" type="revolute">{link}{_origin(t)}<axis xyz="{ax}"/>'
            f'<limit lower="{lo!r}" upper="{hi!r}" effort="1000.0" velocity="1000.0"/></joint>'
        )
    lines.append("</robot>")
    return "\n".join(lines) + "\n"
