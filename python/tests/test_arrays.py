"""The matrices of an analysis as numpy arrays: equal to the CLI's JSON where it holds them, N
equal to the blocks C A^(2k+1) B of the linear model and to an independent build of eq. (7)
from the model's matrices, and the contact Jacobians equal to finite differences of the inverse
kinematics (J dq = W^T dx: eq. (1))."""

from __future__ import annotations

import numpy as np
import pytest

import dynshape
from test_dynshape import cli_json


@pytest.mark.parametrize("name", ["hexagon", "trifinger_peg", "allegro_sugar_box"])
def test_the_arrays_equal_the_clis_json(name):
    a = dynshape.Scenario.builtin(name).analyze()
    d = cli_json("analyze", name)
    fingers = d["fingers"]
    assert a.joint_names == [n for f in fingers for n in f["joint_names"]]
    assert a.q.tolist() == [x for f in fingers for x in f["joint_angles"]]
    assert a.q.shape == (len(a.joint_names),)
    assert a.hand_mass_matrix.tolist() == d["hand_mass_matrix"]
    assert [j.tolist() for j in a.contact_jacobians] == [f["contact_jacobian"] for f in fingers]
    assert a.singular_values.tolist() == d["singular_values"]
    # The rotation as a matrix and a quaternion (w, x, y, z) of it.
    r = a.object_rotation
    assert r.shape == (3, 3) and np.allclose(r @ r.T, np.eye(3), atol=1e-12)
    if len(d["object_rotation"]) == 9:
        assert r.ravel().tolist() == d["object_rotation"]
    w, x, y, z = a.object_quaternion
    assert w >= 0 and abs(np.linalg.norm(a.object_quaternion) - 1) < 1e-12
    from_q = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])
    assert np.allclose(from_q, r, atol=1e-12)
    # The library's matrices agree with the JSON's.
    m = a.matrices
    assert m.joint_names == a.joint_names and np.array_equal(m.q, a.q)
    assert np.allclose(m.hand_mass_matrix, a.hand_mass_matrix, rtol=0, atol=1e-15)
    assert np.allclose(m.singular_values, a.singular_values, rtol=1e-12, atol=0)
    assert np.allclose(m.object_rotation, r, atol=1e-15)
    kind = d["n_convention"]["kind"]
    assert kind.replace("_", " ").split()[0] in a.singular_value_units or "K = 0" in a.singular_value_units
    if d["stiffness_is_zero"]:
        assert "K = 0" in a.singular_value_units
    else:
        assert "c depends on the time unit" in a.singular_value_units


@pytest.mark.parametrize("name", ["hexagon", "trifinger_peg"])
def test_n_is_the_linear_models_blocks_and_an_independent_build_of_eq_7(name):
    a = dynshape.Scenario.builtin(name).analyze()
    m = a.matrices
    N, A, B, C = a.output_controllability, a.A, a.B, a.C
    nq = len(a.q)
    # N's singular values are the analysis', and c their ratio.
    s = np.linalg.svd(N, compute_uv=False)
    assert np.allclose(s, a.singular_values, rtol=1e-10, atol=0)
    assert s[0] / s[-1] == pytest.approx(a.condition_number, rel=1e-10)
    # N = [C A B, C A^3 B, ...] (the even powers give zero blocks), block k scaled by t^(2k).
    t2 = m.convention.get("time_unit_s", 1.0) ** 2 if m.convention["kind"] == "time_scaled" else 1.0
    assert m.blocks == (1 if m.stiffness_is_zero else nq)
    assert np.allclose(C @ B, 0, atol=0)
    blocks = [C @ np.linalg.matrix_power(A, 2 * k + 1) @ B * t2**k for k in range(m.blocks)]
    assert np.allclose(np.hstack(blocks), N, rtol=1e-9, atol=1e-12 * np.abs(N).max())
    for got, want in zip(a.output_controllability_blocks, blocks):
        assert np.allclose(got, want, rtol=1e-9, atol=1e-12 * np.abs(want).max())
    # Independent build of eq. (7) from M_H, J, W, E, M_O: M_sys = [M_H J^-1 W^T + J^T W^+ M_O, J^T E].
    J, W, E = m.jacobian, a.grasp_matrix, a.internal_force_basis
    assert J.shape[0] == J.shape[1], "square fingers"
    assert np.allclose(W @ E, 0, atol=1e-12)
    w_pinv = W.T @ np.linalg.inv(W @ W.T)
    msys = np.hstack([m.hand_mass_matrix @ np.linalg.solve(J, W.T) + J.T @ w_pinv @ m.object_mass_matrix, J.T @ E])
    assert np.allclose(msys, m.mass_system, rtol=1e-9, atol=1e-12 * np.abs(msys).max())
    nx = W.shape[0]
    bx = np.linalg.inv(msys)[:nx]
    assert np.allclose(bx, m.input_map, rtol=1e-8, atol=1e-10 * np.abs(bx).max())
    # K = B_x G (the paper's stiffness), and N rebuilt from P, B_x and K.
    assert m.stiffness_model == "paper"
    assert np.allclose(a.stiffness, bx @ m.gravity_stiffness, rtol=1e-8, atol=1e-10 * max(np.abs(a.stiffness).max(), 1))
    ref = np.hstack([m.output_map @ np.linalg.matrix_power(-a.stiffness * t2, k) @ bx for k in range(m.blocks)])
    assert np.allclose(ref, N, rtol=1e-7, atol=1e-9 * np.abs(N).max())
    s_ref = np.linalg.svd(ref, compute_uv=False)
    assert s_ref[0] / s_ref[-1] == pytest.approx(a.condition_number, rel=1e-7)


@pytest.mark.parametrize("name", ["hexagon", "three_finger_prism"])
def test_contact_jacobians_equal_finite_differences_of_the_inverse_kinematics(name):
    # Moving the object by dx moves every contact point by W^T dx (eq. (1)); the fingers follow
    # with dq, so J dq = W^T dx to second order in the step. (Point fingertips: a fingertip
    # sphere's inverse kinematics re-places the sphere's centre, not the contact point fixed in
    # the fingertip that J moves, so the identity holds for its centre only.)
    s = dynshape.Scenario.builtin(name)
    a = s.analyze()
    m = a.matrices
    pos = np.array(s.to_dict()["object"]["pose"]["position"], dtype=float)
    h = 1e-6
    for axis in range(len(pos)):
        def q_at(sign):
            p = pos.copy()
            p[axis] += sign * h
            return s.with_overrides({"object.pose.position": p.tolist()}).analyze().q
        dq = (q_at(1) - q_at(-1)) / (2 * h)
        dx = np.zeros(W_rows := m.grasp_matrix.shape[0])
        dx[axis] = 1.0
        assert W_rows in (3, 6)
        assert np.allclose(m.jacobian @ dq, m.grasp_matrix.T @ dx, atol=1e-6), axis
        # The unrestricted per-finger Jacobians of the JSON give the same contact motion.
        off = 0
        for jac in a.contact_jacobians:
            n = jac.shape[1]
            v = jac @ dq[off:off + n]
            off += n
            assert np.allclose(v[:len(pos)], np.eye(len(pos))[axis], atol=1e-6)
