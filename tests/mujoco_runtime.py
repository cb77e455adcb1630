"""MuJoCo at run time for redyn's MJCF export: loading it with tight constraints, mapping
states and accelerations between redyn's q and MuJoCo's qpos (used by tests/test_mjcf.py
and benchmarks/bench_peers.py; the export itself is ``redyn.export.mjcf``)."""

from __future__ import annotations

import numpy as np

from redyn.export.mjcf import _Layout, invweight_scale, joint_state, layout_for, to_mjcf
from redyn.io.load import as_model


def load_mujoco(model, tight: bool = True, merge_rigid: bool = True):
    """(MjModel, MjData) of ``to_mjcf(model)``; with ``tight``, the constraint regulariser
    is shrunk by scaling ``body_invweight0`` (and the tendons' and dofs' invweight0) by
    ``invweight_scale(model)`` — the one setting MJCF cannot express (see the module notes)."""
    import mujoco
    model = as_model(model)
    mj = mujoco.MjModel.from_xml_string(to_mjcf(model, merge_rigid=merge_rigid))
    if tight:
        scale = invweight_scale(model)
        mj.body_invweight0[:] *= scale
        mj.dof_invweight0[:] *= scale
        if mj.ntendon:
            mj.tendon_invweight0[:] *= scale
    return mj, mujoco.MjData(mj)


# ----------------------------------------------------------------------------- states
def _addresses(mj, lay: _Layout):
    import mujoco
    out = []
    for j in lay.joints:
        jid = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, j.name)
        if jid < 0:
            raise ValueError(f"the MuJoCo model has no joint '{j.name}': not redyn's export "
                             "of this model")
        out.append((int(mj.jnt_qposadr[jid]), int(mj.jnt_dofadr[jid])))
    return out


def mujoco_state(model, mj, q, qdot):
    """(qpos (nq,), qvel (nv,)) of the exported MuJoCo model ``mj`` for redyn's (q, q̇).

    Link hinges: relative angle row · q + offset; dyad hinges, barrel hinges and slides:
    from redyn's placed dyad bodies and cylinder closures (``mjcf.joint_state``), so the
    state satisfies every constraint at position and velocity level."""
    model = as_model(model)
    lay = layout_for(model, mj)
    val, rate = joint_state(model, lay, np.asarray(q, float).ravel(),
                            np.asarray(qdot, float).ravel())
    qpos, qvel = np.array(mj.qpos0, float), np.zeros(mj.nv)
    for k, (qa, da) in enumerate(_addresses(mj, lay)):
        qpos[qa], qvel[da] = val[k], rate[k]
    return qpos, qvel


def coordinate_map(model, mj) -> np.ndarray:
    """(n, nv) P with q̈ = P qacc (and q̇ = P qvel): redyn's coordinates from the hinges."""
    model = as_model(model)
    lay = layout_for(model, mj)
    P = np.zeros((model.n, mj.nv))
    adr = dict(zip([j.name for j in lay.joints], _addresses(mj, lay)))
    for col, name in enumerate(lay.basis):
        P[:, adr[name][1]] = lay.basis_inverse[:, col]
    return P


def coordinate_accelerations(model, mj, qacc) -> np.ndarray:
    """redyn's q̈ (n,) from MuJoCo's qacc (nv,)."""
    return coordinate_map(model, mj) @ np.asarray(qacc, float)


def set_state(model, mj, data, q, qdot, f) -> None:
    """Write redyn's (q, q̇) and the cylinder forces f (N) into ``data`` (no computation)."""
    qpos, qvel = mujoco_state(model, mj, q, qdot)
    data.qpos[:], data.qvel[:] = qpos, qvel
    data.ctrl[:] = np.asarray(f, float)
    data.act[:] = 0.0


def forward_dynamics(model, mj, data, q, qdot, f) -> np.ndarray:
    """MuJoCo's q̈ (n,) at redyn's state (q, q̇) with cylinder forces f: ``mj_forward``."""
    import mujoco
    set_state(model, mj, data, q, qdot, f)
    mujoco.mj_forward(mj, data)
    return coordinate_accelerations(model, mj, data.qacc)


def exact_constrained_qacc(mj, data) -> np.ndarray:
    """qacc of the hard-constrained machine from MuJoCo's own terms at ``data``'s state
    (call mj_forward first): M a + c = τ, J a + J̇ v = 0, solved by least squares in the
    constraint forces (the parallelograms make J rank-deficient). Equality rows only."""
    import mujoco
    M = np.zeros((mj.nv, mj.nv))
    if hasattr(data, "qM"):                      # MuJoCo 3: mj_fullM(m, dst, M)
        mujoco.mj_fullM(mj, M, data.qM)
    else:                                        # MuJoCo 4: mj_fullM(m, d, dst)
        mujoco.mj_fullM(mj, data, M)
    tau = data.qfrc_passive + data.qfrc_actuator + data.qfrc_applied - data.qfrc_bias
    rows, bias = [], []
    for e in range(mj.neq):
        t = mj.eq_type[e]
        if t == mujoco.mjtEq.mjEQ_CONNECT:
            if mj.eq_objtype[e] != mujoco.mjtObj.mjOBJ_SITE:
                raise ValueError("exact_constrained_qacc expects site-based connects")
            js = []
            for s in mj.eq_obj1id[e], mj.eq_obj2id[e]:
                b, p = mj.site_bodyid[s], data.site_xpos[s]
                jp, jd = np.zeros((3, mj.nv)), np.zeros((3, mj.nv))
                mujoco.mj_jac(mj, data, jp, None, p, b)
                mujoco.mj_jacDot(mj, data, jd, None, p, b)
                js.append((jp, jd))
            rows.append(js[0][0] - js[1][0])
            bias.append((js[0][1] - js[1][1]) @ data.qvel)
        elif t == mujoco.mjtEq.mjEQ_TENDON:
            tid = mj.eq_obj1id[e]
            jt = np.zeros(mj.nv)
            adr, num = mj.tendon_adr[tid], mj.tendon_num[tid]
            for w in range(adr, adr + num):
                jt[mj.jnt_dofadr[mj.wrap_objid[w]]] = mj.wrap_prm[w]
            rows.append(jt[None, :])
            bias.append(np.zeros(1))
        else:
            raise ValueError(f"unsupported equality type {t}")
    if not rows:
        return np.linalg.solve(M, tau)
    J, b = np.vstack(rows), np.concatenate(bias)
    Minv_JT = np.linalg.solve(M, J.T)
    a0 = np.linalg.solve(M, tau)
    A = J @ Minv_JT
    lam = np.linalg.lstsq(A, -(J @ a0 + b), rcond=1e-12)[0]
    return a0 + Minv_JT @ lam
