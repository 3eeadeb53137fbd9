"""A user's own models from memory: a hand from URDF text and an object from vertex and face
arrays (or anything with `vertices` and `faces`, as a trimesh.Trimesh) give the built-in's
numbers, and the scenario written with them reruns from its directory alone."""

from __future__ import annotations

import numpy as np
import pytest

import dynshape
from test_dynshape import optional


def read_obj(path):
    v, f = [], []
    for line in path.read_text().splitlines():
        parts = line.split()
        if parts and parts[0] == "v":
            v.append([float(x) for x in parts[1:4]])
        elif parts and parts[0] == "f":
            f.append([int(p.split("/")[0]) - 1 for p in parts[1:4]])
    return np.array(v), np.array(f, dtype=np.int64)


class Mesh:
    """What trimesh.Trimesh offers the loader: `vertices` and `faces` arrays."""

    def __init__(self, vertices, faces):
        self.vertices, self.faces = vertices, faces


@pytest.mark.parametrize("as_object", [False, True])
def test_a_urdf_text_and_mesh_arrays_give_the_builtins_c(tmp_path, as_object):
    builtin = dynshape.Scenario.builtin("trifinger_peg")
    a0 = builtin.analyze()
    files = dynshape.export_builtin("trifinger_peg", tmp_path / "data").parent
    d = builtin.to_dict()
    d.pop("builtin_files")
    urdf_text = (files / d["hand"]["urdf"]).read_text()
    v, f = read_obj(files / d["object"]["shape"]["file"])
    d["hand"]["urdf"] = urdf_text
    if as_object:
        d["object"]["shape"] = Mesh(v, f)
    else:
        d["object"]["shape"] = {"kind": "mesh", "vertices": v, "faces": f}
    out = tmp_path / "mine"
    s = dynshape.Scenario.from_dict(d, directory=out)
    a = s.analyze()
    assert a.condition_number == pytest.approx(a0.condition_number, rel=1e-12, abs=0)
    assert a.object_mass_kg == pytest.approx(a0.object_mass_kg, rel=1e-12)
    assert np.allclose(a.hand_mass_matrix, a0.hand_mass_matrix, rtol=1e-12, atol=1e-18)
    # The scenario and its files rerun from the directory alone.
    assert s.origin == str(out / "scenario.toml")
    again = dynshape.Scenario.from_file(out / "scenario.toml").analyze()
    assert again.condition_number == a.condition_number
    assert sorted(p.suffix for p in out.iterdir()) == [".obj", ".toml", ".urdf"]


def test_models_in_memory_need_a_directory_and_well_formed_arrays(tmp_path):
    d = dynshape.Scenario.builtin("trifinger_peg").to_dict()
    d.pop("builtin_files")
    d["object"]["shape"] = {"kind": "mesh", "vertices": np.zeros((4, 3)), "faces": np.array([[0, 1, 2]])}
    with pytest.raises(dynshape.ScenarioError, match="directory="):
        dynshape.Scenario.from_dict(d)
    d["object"]["shape"]["faces"] = np.array([[0, 1, 7]])
    with pytest.raises(dynshape.ScenarioError, match="object.shape.faces"):
        dynshape.Scenario.from_dict(d, directory=tmp_path)
    d["object"]["shape"]["vertices"] = np.zeros((4, 2))
    with pytest.raises(dynshape.ScenarioError, match="object.shape.vertices"):
        dynshape.Scenario.from_dict(d, directory=tmp_path)


def test_a_hand_from_a_pinocchio_model_gives_the_builtins_c_and_reruns_without_it(tmp_path):
    pin = optional("pinocchio")
    builtin = dynshape.Scenario.builtin("trifinger_peg")
    a0 = builtin.analyze()
    files = dynshape.export_builtin("trifinger_peg", tmp_path / "data").parent
    d = builtin.to_dict()
    d.pop("builtin_files")
    model = pin.buildModelFromUrdf(str(files / d["hand"]["urdf"]))
    d["hand"]["urdf"] = model
    d["object"]["shape"]["file"] = str(files / d["object"]["shape"]["file"])
    out = tmp_path / "from_pinocchio"
    a = dynshape.Scenario.from_dict(d, directory=out).analyze()
    assert a.feasible
    assert a.condition_number == pytest.approx(a0.condition_number, rel=1e-12, abs=0)
    # The hand mass matrix and the contact Jacobians are Pinocchio's own at the analysed q.
    data = model.createData()
    q = np.zeros(model.nq)
    for j in range(1, model.njoints):
        q[model.idx_qs[j]] = a.q[a.joint_names.index(model.names[j])]
    order = [model.idx_vs[model.getJointId(n)] for n in a.joint_names]
    mh = pin.crba(model, data, q)
    mh = np.triu(mh) + np.triu(mh, 1).T
    assert np.allclose(a.hand_mass_matrix, mh[np.ix_(order, order)], rtol=0, atol=1e-15)
    # Contact Jacobians: the tip frame's, moved to the contact point fixed in the fingertip
    # (v_c = v_tip + w x (c - tip)), hand frame = the world frame of the model.
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    off = 0
    for i, finger in enumerate(d["hand"]["fingers"]):
        fid = model.getFrameId(finger["tip_link"])
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        r = a.contact_positions[i] - data.oMf[fid].translation
        skew = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
        j_contact = jac[:3] - skew @ jac[3:]
        n = a.contact_jacobians[i].shape[1]
        cols = order[off:off + n]
        off += n
        assert np.allclose(a.contact_jacobians[i], j_contact[:, cols], rtol=0, atol=1e-15)
    # The URDF written reruns with no Pinocchio object around.
    (urdf,) = out.glob("*.urdf")
    assert "<robot" in urdf.read_text()
    again = dynshape.Scenario.from_file(out / "scenario.toml").analyze()
    assert again.condition_number == a.condition_number


def mujoco_trifinger(mujoco, urdf_path):
    """The TriFingerPro's URDF compiled by MuJoCo, its fixed links kept (fusestatic off) and its
    meshes dropped (the model needs no geometry)."""
    import re

    t = urdf_path.read_text()
    t = re.sub(r"<visual>.*?</visual>", "", t, flags=re.S)
    t = re.sub(r"<collision>.*?</collision>", "", t, flags=re.S)
    t = re.sub(r"(<robot[^>]*>)", r'\1<mujoco><compiler fusestatic="false" discardvisual="true"/></mujoco>', t, count=1)
    return mujoco.MjModel.from_xml_string(t)


def test_a_hand_from_a_mujoco_model_gives_the_builtins_c_and_reruns_without_it(tmp_path):
    mujoco = optional("mujoco")
    builtin = dynshape.Scenario.builtin("trifinger_peg")
    a0 = builtin.analyze()
    files = dynshape.export_builtin("trifinger_peg", tmp_path / "data").parent
    d = builtin.to_dict()
    d.pop("builtin_files")
    model = mujoco_trifinger(mujoco, files / d["hand"]["urdf"])
    d["hand"]["urdf"] = model
    d["object"]["shape"]["file"] = str(files / d["object"]["shape"]["file"])
    out = tmp_path / "from_mujoco"
    a = dynshape.Scenario.from_dict(d, directory=out).analyze()
    assert a.feasible
    assert a.condition_number == pytest.approx(a0.condition_number, rel=1e-12, abs=0)
    # The hand mass matrix is MuJoCo's mj_fullM at the analysed q.
    data = mujoco.MjData(model)
    names = [model.jnt(j).name for j in range(model.njnt)]
    for j, n in enumerate(names):
        data.qpos[model.jnt_qposadr[j]] = a.q[a.joint_names.index(n)]
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    if hasattr(data, "qM"):  # MuJoCo 3: mj_fullM(m, dst, qM)
        mujoco.mj_fullM(model, full, data.qM)
    else:  # MuJoCo 4: mj_fullM(m, d, dst)
        mujoco.mj_fullM(model, data, full)
    order = [model.jnt_dofadr[names.index(n)] for n in a.joint_names]
    assert np.allclose(a.hand_mass_matrix, full[np.ix_(order, order)], rtol=0, atol=1e-15)
    again = dynshape.Scenario.from_file(out / "scenario.toml").analyze()
    assert again.condition_number == a.condition_number
