"""A redyn machine in Pinocchio: kinematic tree, loop closures, constrained dynamics.

Built from ``model.mechanism`` alone (not from redyn's MJCF export):

* each link is a body on a revolute joint about X (``JointModelRX``) at its joint point on
  its parent; the joint value is the link's angle relative to its parent (rad). A link with
  a constant relative angle, or one sharing parent, joint point and angle with an earlier
  sibling, is welded (``appendBodyToJoint``) instead;
* each cylinder is a barrel on an RX joint at its fixed pivot (value: the cylinder's
  absolute angle) and a rod on a prismatic joint along the barrel's local Y
  (``JointModelPY``, value: the pin-to-pin length d);
* every ``[loops]`` pair and every rod eye is a point coincidence: a 3-D point contact
  (``RigidConstraintModel(CONTACT_3D, ...)``, placements at the two points, LOCAL frame).

Two ways to the constrained accelerations:

* ``kkt_qacc``: the KKT system written out with ``crba`` (M), ``rnea(q, v, 0)`` (C v + g),
  ``getFrameJacobian`` (point Jacobians, LOCAL_WORLD_ALIGNED) and
  ``getFrameClassicalAcceleration`` with zero acceleration (J̇ v); the parallelograms make
  the constraint Jacobian rank-deficient, so it is compressed to its row space by an SVD
  first. Exact to round-off.
* ``PinocchioMachine.constraint_dynamics``: ``pin.constraintDynamics`` (Pinocchio's
  constrained articulated-body algorithm) with the proximal settings below, which handle the
  redundant rows by themselves; used for timing.

``cpp_source(machine, ...)`` writes the same model and constraints as a C++ program (a
timing loop of ``constraintDynamics``) for benchmarks/bench_peers.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

# Proximal settings of pin.constraintDynamics. The parallelograms leave one constraint row
# redundant, so the constraint forces are not unique and Pinocchio's own residual test never
# passes (it always runs max_iter iterations); the accelerations converge regardless: with
# mu = 1e-12 they change by < 1e-14 (relative) after the 3rd iteration, and agree with an
# exact KKT solve to ~3e-14 (1 iteration: 1e-7, 2: 1e-13; mu = 1e-10 needs 3 as well,
# mu >= 1e-6 tens). So: mu = 1e-12, 3 iterations.
PROX_ACCURACY = 1e-12
PROX_MU = 1e-12
PROX_MAX_ITER = 3


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _e3(p) -> np.ndarray:
    return np.array([0.0, float(p[0]), float(p[1])])


def _inertia(mass: float, com3, ixx: float) -> pin.Inertia:
    side = 0.5 * ixx + 1e-9   # out of plane: never enters planar motion (X principal)
    return pin.Inertia(float(mass), np.asarray(com3, float), np.diag([ixx, side, side]))


@dataclass
class PinocchioMachine:
    """A redyn model's machine in Pinocchio, with the maps to and from redyn's (q, q̇)."""

    model: object                  # redyn Model
    pm: pin.Model
    frames: dict                   # "link.P" / "act.rod_eye" -> frame id
    hinges: list                   # (joint id, row (n,), offset) of the link joints
    cylinders: list                # (name, swing joint id, stroke joint id)
    constraints: list              # (name, frame a, frame b)
    basis: np.ndarray              # (n, nv) q̇ = basis @ v
    contact_models: object = None
    data: pin.Data = field(default=None)
    contact_datas: object = None
    prox: pin.ProximalSettings = None

    # -- states ----------------------------------------------------------------------
    def state(self, q, qdot):
        """(q_pin (nq,), v (nv,)) for redyn's (q, q̇): every constraint satisfied."""
        q, qdot = np.asarray(q, float), np.asarray(qdot, float)
        qp, v = np.zeros(self.pm.nq), np.zeros(self.pm.nv)
        for jid, row, off in self.hinges:
            j = self.pm.joints[jid]
            qp[j.idx_q], v[j.idx_v] = row @ q + off, row @ qdot
        pts = self.model.points(q)
        mech = self.model.mechanism
        rates = self._cylinder_rates(q, qdot)             # redyn's closures J_k q̇
        for k, (name, swing, stroke) in enumerate(self.cylinders):
            act = mech.actuators[name]
            link, point = act.rod_eye
            r = pts[f"{link}.{point}"] - np.asarray(act.barrel_pivot, float)
            qp[self.pm.joints[swing].idx_q] = math.atan2(r[1], r[0])
            v[self.pm.joints[swing].idx_v] = rates[2 * k]
            qp[self.pm.joints[stroke].idx_q] = float(np.linalg.norm(r))
            v[self.pm.joints[stroke].idx_v] = rates[2 * k + 1]
        return qp, v

    def _cylinder_rates(self, q, qdot) -> np.ndarray:
        """[θ̇_1, ḋ_1, θ̇_2, ḋ_2, ...] of the cylinders at (q, q̇)."""
        import casadi as ca
        if not hasattr(self, "_rates"):
            s = self.model.symbolic
            outs = [ca.mtimes(s.closures[n].J, s.qdot) for n, _, _ in self.cylinders]
            self._rates = ca.Function("rates", [s.q, s.qdot], [ca.vertcat(*outs)])
        return np.array(self._rates(q, qdot)).ravel()

    def tau(self, f) -> np.ndarray:
        tau = np.zeros(self.pm.nv)
        for k, (_, _, stroke) in enumerate(self.cylinders):
            tau[self.pm.joints[stroke].idx_v] = f[k]
        return tau

    def coordinates(self, a) -> np.ndarray:
        """redyn's q̈ from Pinocchio's a (nv,)."""
        return self.basis @ a

    # -- dynamics --------------------------------------------------------------------
    def kkt_qacc(self, qp, v, tau) -> np.ndarray:
        """Constrained accelerations by an explicit KKT solve (see the module notes)."""
        pm, data = self.pm, self.data
        M = pin.crba(pm, data, qp)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.rnea(pm, data, qp, v, np.zeros(pm.nv))
        pin.forwardKinematics(pm, data, qp, v, np.zeros(pm.nv))
        pin.computeJointJacobians(pm, data, qp)
        pin.updateFramePlacements(pm, data)
        rows, bias = [], []
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for _, fa, fb in self.constraints:
            Ja = pin.getFrameJacobian(pm, data, fa, lwa)[:3]
            Jb = pin.getFrameJacobian(pm, data, fb, lwa)[:3]
            aa = pin.getFrameClassicalAcceleration(pm, data, fa, lwa).linear
            ab = pin.getFrameClassicalAcceleration(pm, data, fb, lwa).linear
            rows.append((Ja - Jb)[1:])          # the plane's Y, Z rows (X is identically 0)
            bias.append((aa - ab)[1:])
        J, b = np.vstack(rows), np.concatenate(bias)
        U, S, _ = np.linalg.svd(J, full_matrices=False)
        keep = S > 1e-10 * S[0]
        Jr, br = U[:, keep].T @ J, U[:, keep].T @ b
        nv, nc = pm.nv, Jr.shape[0]
        K = np.block([[M, Jr.T], [Jr, np.zeros((nc, nc))]])
        sol = np.linalg.solve(K, np.concatenate([tau - h, -br]))
        return sol[:nv]

    def constraint_dynamics(self, qp, v, tau) -> np.ndarray:
        """``pin.constraintDynamics`` (proximal algorithm) — returns a (nv,)."""
        return pin.constraintDynamics(self.pm, self.data, qp, v, tau, self.contact_models,
                                      self.contact_datas, self.prox)

    def forward_dynamics(self, q, qdot, f, method: str = "kkt") -> np.ndarray:
        """redyn's q̈ (n,) computed by Pinocchio at redyn's state."""
        qp, v = self.state(q, qdot)
        fn = self.kkt_qacc if method == "kkt" else self.constraint_dynamics
        return self.coordinates(fn(qp, v, self.tau(f)))


def build(model) -> PinocchioMachine:
    """Pinocchio model, constraints and data of a redyn ``Model``."""
    mech = model.mechanism
    links = mech.links
    pm = pin.Model()
    pm.name = mech.name
    pm.gravity = pin.Motion(np.array([0.0, 0.0, -mech.gravity]), np.zeros(3))
    frames, hinges = {}, []
    host: dict[str, tuple[int, pin.SE3]] = {}     # link -> (joint id, link frame in joint)

    def row_of(name):
        return np.asarray(links[name].angle[0], float)

    children: dict = {None: []}
    for name, link in links.items():
        children.setdefault(link.parent, []).append(name)
        children.setdefault(name, [])

    # Depth first: Pinocchio needs every subtree's joints contiguous (crba relies on it).
    def visit(name, pj, pf, prow, poff):
        link = links[name]
        row, off = row_of(name) - prow, link.angle[1] - poff
        at = pf * pin.SE3(np.eye(3), _e3(link.origin))          # the joint point
        sibling = None
        for other in children[link.parent]:
            if other == name:
                break
            if (np.allclose(links[other].origin, link.origin)
                    and np.allclose(row_of(other), row_of(name))):
                sibling = other
                break
        if np.all(np.abs(row) < 1e-12):                        # welded to the parent
            jid, frame = pj, at * pin.SE3(_rx(off), np.zeros(3))
        elif sibling is not None:                              # welded to the sibling
            sj, sf = host[sibling]
            jid = sj
            frame = sf * pin.SE3(_rx(link.angle[1] - links[sibling].angle[1]), np.zeros(3))
        else:
            jid = pm.addJoint(pj, pin.JointModelRX(), at, f"{name}")
            hinges.append((jid, row, float(off)))
            frame = pin.SE3.Identity()
        host[name] = (jid, frame)
        pm.appendBodyToJoint(jid, frame.act(_inertia(link.body.mass, _e3(link.body.com),
                                                     link.body.inertia)), pin.SE3.Identity())
        for pname, p in link.points.items():
            placement = frame * pin.SE3(np.eye(3), _e3(p))
            frames[f"{name}.{pname}"] = pm.addFrame(
                pin.Frame(f"{name}.{pname}", jid, placement, pin.FrameType.OP_FRAME))
        for child in children[name]:
            visit(child, jid, frame, row_of(name), link.angle[1])

    for name in children[None]:
        visit(name, 0, pin.SE3.Identity(), np.zeros(mech.n), 0.0)

    cylinders, constraints = [], []
    for aname, act in mech.actuators.items():
        swing = pm.addJoint(0, pin.JointModelRX(), pin.SE3(np.eye(3), _e3(act.barrel_pivot)),
                            f"{aname}_swing")
        pm.appendBodyToJoint(swing, _inertia(act.barrel.mass, _e3([act.barrel.com, 0]),
                                             act.barrel.inertia), pin.SE3.Identity())
        stroke = pm.addJoint(swing, pin.JointModelPY(), pin.SE3.Identity(), f"{aname}_stroke")
        pm.appendBodyToJoint(stroke, _inertia(act.rod.mass, _e3([-act.rod.com, 0]),
                                              act.rod.inertia), pin.SE3.Identity())
        frames[f"{aname}.rod_eye"] = pm.addFrame(
            pin.Frame(f"{aname}.rod_eye", stroke, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
        cylinders.append((aname, swing, stroke))
        constraints.append((f"{aname}_eye", frames[f"{aname}.rod_eye"],
                            frames[f"{act.rod_eye[0]}.{act.rod_eye[1]}"]))
    for lname, a, b in mech.loops:
        constraints.append((f"loop_{lname}", frames[a], frames[b]))

    # q̇ from v: n hinges whose rows are independent (unit rows first)
    order = sorted(hinges, key=lambda h: (np.count_nonzero(np.abs(h[1]) > 1e-12) != 1, h[0]))
    chosen, rows = [], np.zeros((0, mech.n))
    for h in order:
        trial = np.vstack([rows, h[1]])
        if np.linalg.matrix_rank(trial) > rows.shape[0]:
            chosen.append(h)
            rows = trial
    if len(chosen) != mech.n:
        raise ValueError("the link joints do not determine every coordinate")
    Binv = np.linalg.inv(rows)
    basis = np.zeros((mech.n, pm.nv))
    for col, (jid, _, _) in enumerate(chosen):
        basis[:, pm.joints[jid].idx_v] = Binv[:, col]

    contact_models = pin.StdVec_RigidConstraintModel()
    for cname, fa, fb in constraints:
        A, B = pm.frames[fa], pm.frames[fb]
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, pm, A.parentJoint,
                                      A.placement, B.parentJoint, B.placement,
                                      pin.ReferenceFrame.LOCAL)
        cm.name = cname
        contact_models.append(cm)
    data = pm.createData()
    contact_datas = pin.StdVec_RigidConstraintData()
    for cm in contact_models:
        contact_datas.append(cm.createData())
    pin.initConstraintDynamics(pm, data, contact_models, contact_datas)
    prox = pin.ProximalSettings(PROX_ACCURACY, PROX_MU, PROX_MAX_ITER)
    return PinocchioMachine(model, pm, frames, hinges, cylinders, constraints, basis,
                            contact_models, data, contact_datas, prox)


# ----------------------------------------------------------------------------- C++
def _cpp_vec(a) -> str:
    return ", ".join(repr(float(x)) for x in np.ravel(a))


def _cpp_se3(M: pin.SE3) -> str:
    R = np.asarray(M.rotation)
    return (f"SE3((Eigen::Matrix3d() << {_cpp_vec(R)}).finished(), "
            f"Eigen::Vector3d({_cpp_vec(M.translation)}))")


def cpp_source(machine: PinocchioMachine) -> str:
    """A C++ program with the same Pinocchio model and constraints. ``prog STATES K N``:
    STATES holds K rows [q (nq), v (nv), tau (nv)] of doubles; it prints the K
    accelerations (one line each), then "ns_per_call X" of ``constraintDynamics`` over N
    calls cycling through the states."""
    pm = machine.pm
    joint_types = {"JointModelRX": "JointModelRX()", "JointModelPY": "JointModelPY()"}
    lines = []
    for i in range(1, pm.njoints):
        kind = pm.joints[i].shortname()
        if kind not in joint_types:
            raise ValueError(f"joint type {kind} not supported by cpp_source")
        I = pm.inertias[i]
        lines.append(f"  {{ JointIndex j = model.addJoint({pm.parents[i]}, {joint_types[kind]}, "
                     f"{_cpp_se3(pm.jointPlacements[i])}, \"{pm.names[i]}\");")
        lines.append(f"    model.appendBodyToJoint(j, Inertia({float(I.mass)!r}, "
                     f"Eigen::Vector3d({_cpp_vec(I.lever)}), (Eigen::Matrix3d() << "
                     f"{_cpp_vec(I.inertia)}).finished()), SE3::Identity()); }}")
    cons = []
    for cm in machine.contact_models:
        cons.append(f"  cms.push_back(RigidConstraintModel(CONTACT_3D, model, {cm.joint1_id}, "
                    f"{_cpp_se3(cm.joint1_placement)}, {cm.joint2_id}, "
                    f"{_cpp_se3(cm.joint2_placement)}, LOCAL));")
    g = pm.gravity.linear
    prox = machine.prox
    nl = chr(10)
    return f"""// generated by benchmarks/peers_pinocchio.py: {pm.name} in Pinocchio
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>
using namespace pinocchio;
int main(int argc, char** argv) {{
  if (argc < 4) {{ std::fprintf(stderr, "usage: STATES K N\\n"); return 2; }}
  const int NQ = {pm.nq}, NV = {pm.nv}, W = {pm.nq + 2 * pm.nv};
  long K = std::atol(argv[2]), N = std::atol(argv[3]);
  std::vector<double> S(K * W);
  FILE* fp = std::fopen(argv[1], "rb");
  if (!fp || std::fread(S.data(), sizeof(double), S.size(), fp) != S.size()) return 1;
  std::fclose(fp);
  Model model;
  model.gravity.linear(Eigen::Vector3d({_cpp_vec(g)}));
{nl.join(lines)}
  PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(RigidConstraintModel) cms;
{nl.join(cons)}
  Data data(model);
  PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(RigidConstraintData) cds;
  for (const auto& cm : cms) cds.push_back(RigidConstraintData(cm));
  initConstraintDynamics(model, data, cms, cds);
  ProximalSettings prox({prox.absolute_accuracy!r}, {prox.mu!r}, {prox.max_iter});
  std::vector<Eigen::VectorXd> q(K), v(K), tau(K);
  for (long k = 0; k < K; ++k) {{
    q[k] = Eigen::Map<const Eigen::VectorXd>(S.data() + k * W, NQ);
    v[k] = Eigen::Map<const Eigen::VectorXd>(S.data() + k * W + NQ, NV);
    tau[k] = Eigen::Map<const Eigen::VectorXd>(S.data() + k * W + NQ + NV, NV);
    const Eigen::VectorXd& a = constraintDynamics(model, data, q[k], v[k], tau[k], cms, cds, prox);
    for (int i = 0; i < NV; ++i) std::printf("%.17g%c", a[i], i + 1 < NV ? ' ' : '\\n');
  }}
  double sink = 0;
  auto t0 = std::chrono::steady_clock::now();
  for (long i = 0; i < N; ++i) {{
    long k = i % K;
    sink += constraintDynamics(model, data, q[k], v[k], tau[k], cms, cds, prox)[0];
  }}
  auto t1 = std::chrono::steady_clock::now();
  double ns = std::chrono::duration<double, std::nano>(t1 - t0).count() / (double)N;
  std::printf("ns_per_call %.3f sink %g\\n", ns, sink);
  return 0;
}}
"""
