"""A redyn machine in Pinocchio: kinematic tree, loop closures, constrained dynamics.

Built from ``model.mechanism`` alone (not from redyn's MJCF export):

* each link is a body on a revolute joint about X (``JointModelRX``) at its joint point on
  its parent; the joint value is the link's angle relative to its parent (rad). A sliding
  link (a telescopic stage) is on a prismatic joint along its own x axis (``JointModelPY``
  in a frame turned by its constant relative angle), value its slide s (m). A link with
  a constant relative angle, or one sharing parent, joint point and angle with an earlier
  sibling, is welded (``appendBodyToJoint``) instead;
* each RRR dyad body (DESIGN.md 3b) is on an RX joint at its outer pin on the body that
  carries that pin (value: its angle relative to that body); the frame of its points is
  its file frame moved to that pin;
* each cylinder is a barrel on an RX joint at its pivot, on the frame or on the body that
  carries it (value: the cylinder's angle relative to that body), and a rod on a prismatic
  joint along the barrel's local Y (``JointModelPY``, value: the pin-to-pin length d);
* every ``[loops]`` pair, every dyad's inner pin and every rod eye is a point coincidence:
  a 3-D point contact (``RigidConstraintModel(CONTACT_3D, ...)``, LOCAL frame).

The joints are added depth first (each subtree contiguous, as Pinocchio requires). The
joint values off the link hinges come from redyn's positions (placed points, cylinder
closures), their rates by forward-mode AD of those positions.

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


def _inertia(mass: float, com3, ixx: float, tensor=None) -> pin.Inertia:
    """A body's inertia in its frame (plane normal X): the full ``tensor`` (3, 3), in that
    frame, of a slewing machine's body, else the planar lamina's moments."""
    if tensor is not None:
        return pin.Inertia(float(mass), np.asarray(com3, float), np.asarray(tensor, float))
    side = 0.5 * ixx + 1e-9   # out of plane: never enters planar motion (X principal)
    return pin.Inertia(float(mass), np.asarray(com3, float), np.diag([ixx, side, side]))


_PLANE = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]])   # (x, y, z = n) -> (n, x, y)


def _body3(body, com3, slewing: bool):
    """(com (3,), tensor or None) of a link or dyad body in its Pinocchio frame."""
    if not slewing:
        return com3, None
    T = body.tensor if body.tensor is not None else np.diag([0.0, 0.0, body.inertia])
    return com3 + np.array([body.lateral, 0.0, 0.0]), _PLANE @ np.asarray(T, float) @ _PLANE.T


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
    dyad_hosts: list = field(default_factory=list)   # (dyad body, host) in order
    nonlinear: list = field(default_factory=list)    # (joint id, ref or None): dyads, cylinders
    contact_models: object = None
    slew: int | None = None        # a slewing machine's slew joint id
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
        val, rate = self._joint_values(q, qdot)
        for k, (jid, ref) in enumerate(self.nonlinear):
            j = self.pm.joints[jid]
            x = val[k] if ref is None else ref + (val[k] - ref + math.pi) % (2 * math.pi) - math.pi
            qp[j.idx_q], v[j.idx_v] = x, rate[k]
        return qp, v

    def _joint_values(self, q, qdot):
        """Values and rates of the ``nonlinear`` joints: dyad bodies' angles relative to
        their hosts and the cylinders' [θ relative to the barrel's host, d], from redyn's
        placed points and closures (positions), rates by forward-mode AD of those."""
        import casadi as ca
        if not hasattr(self, "_values"):
            s, mech = self.model.symbolic, self.model.mechanism

            def angle(body):
                return s.placement.body_angle(body or "ground")

            out = [angle(b) - angle(h) for b, h in self.dyad_hosts]
            for name, _, _ in self.cylinders:
                act = mech.cylinders[name]
                out += [s.closures[name].theta - angle(act.barrel_link), s.closures[name].d]
            val = ca.vertcat(*out)
            self._values = ca.Function("values", [s.q, s.qdot],
                                       [val, ca.jtimes(val, s.q, s.qdot)])
        return (np.array(x).ravel() for x in self._values(q, qdot))

    def tau(self, f) -> np.ndarray:
        """Joint torques (nv,) of the actuator forces f (m,), in the model's order (a swing
        drive's torque on the slew joint)."""
        tau = np.zeros(self.pm.nv)
        stroke = {name: st for name, _, st in self.cylinders}
        for k, name in enumerate(self.model.actuator_names):
            jid = stroke.get(name, self.slew)
            tau[self.pm.joints[jid].idx_v] = f[k]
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
            rows3 = slice(0, 3) if self.slew is not None else slice(1, 3)
            rows.append((Ja - Jb)[rows3])       # planar: the Y, Z rows (X is identically 0)
            bias.append((aa - ab)[rows3])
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
    sliders = [dy.name for dy in mech.dyads if dy.guide is not None]
    if sliders:
        raise NotImplementedError(f"{mech.name}: RRP dyads (sliders: {', '.join(sliders)}) "
                                  "are not built in Pinocchio here")
    links = mech.links
    pm = pin.Model()
    pm.name = mech.name
    pm.gravity = pin.Motion(np.array([0.0, 0.0, -mech.gravity]), np.zeros(3))
    frames, hinges, nonlinear, dyad_hosts = {}, [], [], []
    host: dict[str, tuple[int, pin.SE3]] = {}     # body -> (joint id, its frame in joint)
    shift: dict[str, np.ndarray] = {}             # dyad body -> its hinge pin (own frame)

    def row_of(name):
        return np.asarray(links[name].angle[0], float)

    # The tree: links under their parents; each dyad body under the body carrying its outer
    # pin; each barrel under the body carrying its pivot (None: the frame).
    children: dict = {None: []}
    for name, link in links.items():
        children.setdefault(link.parent, []).append(("link", name))
        children.setdefault(name, [])
    for dyad in mech.dyads:
        for body, outer in zip(dyad.bodies, dyad.outer):
            h = None if outer[0] == "ground" else outer[0]
            children.setdefault(h, []).append(("dyad", (body, outer)))
            children.setdefault(body.name, [])
            dyad_hosts.append((body.name, h))
    for aname, act in mech.cylinders.items():
        children.setdefault(act.barrel_link, []).append(("cylinder", aname))
    slewing = mech.slew is not None

    def local(hname, p):
        """A point (2,) of body ``hname``'s own frame in its Pinocchio frame, 3-D."""
        return _e3(np.asarray(p, float) - shift.get(hname, 0.0))

    def add_points(name, jid, frame, points):
        for pname, p in points.items():
            placement = frame * pin.SE3(np.eye(3), local(name, p))
            frames[f"{name}.{pname}"] = pm.addFrame(
                pin.Frame(f"{name}.{pname}", jid, placement, pin.FrameType.OP_FRAME))

    # Depth first: Pinocchio needs every subtree's joints contiguous (crba relies on it).
    def visit_link(name, pj, pf, prow, poff):
        link = links[name]
        row, off = row_of(name) - prow, link.angle[1] - poff
        at = pf * pin.SE3(np.eye(3), _e3(link.origin))          # the joint point
        sibling = None
        for kind, other in children[link.parent] if link.slide is None else ():
            if other == name:
                break
            if (kind == "link" and np.allclose(links[other].origin, link.origin)
                    and np.allclose(row_of(other), row_of(name))):
                sibling = other
                break
        if link.slide is not None:       # a telescopic stage: prismatic along its x axis
            at = pf * pin.SE3(_rx(off), _e3(link.origin))       # its point at s = 0
            jid = pm.addJoint(pj, pin.JointModelPY(), at, f"{name}")
            hinges.append((jid, np.asarray(link.slide.coeffs, float), float(link.slide.offset)))
            frame = pin.SE3.Identity()
        elif np.all(np.abs(row) < 1e-12):                      # welded to the parent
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
        com, T = _body3(link.body, _e3(link.body.com), slewing)
        pm.appendBodyToJoint(jid, frame.act(_inertia(link.body.mass, com, link.body.inertia, T)),
                             pin.SE3.Identity())
        add_points(name, jid, frame, link.points)
        visit_children(name, jid, frame, row_of(name), link.angle[1])

    def visit_dyad(item, hname, pj, pf):
        body, (_, host_point, own_point) = item
        hp = (mech.points[host_point] if hname is None else
              (links[hname].points if hname in links else dyad_points[hname])[host_point])
        at = pf * pin.SE3(np.eye(3), _e3(hp) if hname is None else local(hname, hp))
        shift[body.name] = np.asarray(body.points[own_point], float)
        jid = pm.addJoint(pj, pin.JointModelRX(), at, body.name)
        nonlinear.append(jid)
        host[body.name] = (jid, pin.SE3.Identity())
        com, T = _body3(body.body, local(body.name, body.body.com), slewing)
        pm.appendBodyToJoint(jid, _inertia(body.body.mass, com, body.body.inertia, T),
                             pin.SE3.Identity())
        add_points(body.name, jid, pin.SE3.Identity(), body.points)
        visit_children(body.name, jid, pin.SE3.Identity(), np.zeros(mech.n), 0.0)

    def visit_cylinder(aname, hname, pj, pf):
        act = mech.actuators[aname]
        at = pf * pin.SE3(np.eye(3), _e3(act.barrel_pivot) if hname is None
                          else local(hname, act.barrel_pivot))
        swing = pm.addJoint(pj, pin.JointModelRX(), at, f"{aname}_swing")
        axi = [None if not slewing else np.diag([b.inertia, b.inertia_axial, b.inertia])
               for b in (act.barrel, act.rod)]
        pm.appendBodyToJoint(swing, _inertia(act.barrel.mass, _e3([act.barrel.com, 0]),
                                             act.barrel.inertia, axi[0]), pin.SE3.Identity())
        stroke = pm.addJoint(swing, pin.JointModelPY(), pin.SE3.Identity(), f"{aname}_stroke")
        pm.appendBodyToJoint(stroke, _inertia(act.rod.mass, _e3([-act.rod.com, 0]),
                                              act.rod.inertia, axi[1]), pin.SE3.Identity())
        frames[f"{aname}.rod_eye"] = pm.addFrame(
            pin.Frame(f"{aname}.rod_eye", stroke, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
        cylinders.append((aname, swing, stroke))
        nonlinear.extend([swing, stroke])

    def visit_children(hname, pj, pf, prow, poff):
        for kind, item in children.get(hname, []):
            if kind == "link":
                visit_link(item, pj, pf, prow, poff)
            elif kind == "dyad":
                visit_dyad(item, hname, pj, pf)
            else:
                visit_cylinder(item, hname, pj, pf)

    dyad_points = {b.name: b.points for dy in mech.dyads for b in dy.bodies}
    cylinders, constraints = [], []
    root, plane, slew = 0, pin.SE3.Identity(), None
    if slewing:      # the carriage on the slew joint at S; the plane's tree on its plane frame
        sl = mech.slew
        axis = np.asarray(sl.axis, float)
        joint = (pin.JointModelRZ() if np.allclose(axis, [0, 0, 1])
                 else pin.JointModelRevoluteUnaligned(axis))
        slew = root = pm.addJoint(0, joint, pin.SE3(np.eye(3), np.asarray(sl.point, float)),
                                  f"{sl.carriage}_slew")
        row = np.zeros(mech.n)
        row[sl.coordinate] = 1.0
        hinges.append((slew, row, 0.0))
        pm.appendBodyToJoint(slew, pin.Inertia(sl.body.mass, np.asarray(sl.body.com, float),
                                               np.asarray(sl.body.inertia, float)),
                             pin.SE3.Identity())
        plane = pin.SE3(np.asarray(sl.frame, float), np.asarray(sl.origin, float))
    visit_children(None, root, plane, np.zeros(mech.n), 0.0)
    # redyn's value order: the dyad bodies (as dyad_hosts), then [swing, stroke] per cylinder
    by_joint = {pm.names[j]: j for j in nonlinear}
    nonlinear = ([by_joint[b] for b, _ in dyad_hosts]
                 + [j for _, sw, st in sorted(cylinders, key=lambda c: list(mech.actuators)
                                              .index(c[0])) for j in (sw, st)])
    cylinders.sort(key=lambda c: list(mech.actuators).index(c[0]))
    for aname, act in mech.cylinders.items():
        constraints.append((f"{aname}_eye", frames[f"{aname}.rod_eye"],
                            frames[f"{act.rod_eye[0]}.{act.rod_eye[1]}"]))
    for dyad in mech.dyads:
        (b1, b2), (e1, e2) = dyad.bodies, dyad.inner
        constraints.append((f"{dyad.name}_inner", frames[f"{b1.name}.{e1}"],
                            frames[f"{b2.name}.{e2}"]))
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
    machine = PinocchioMachine(model, pm, frames, hinges, cylinders, constraints, basis,
                               dyad_hosts, [(j, None) for j in nonlinear], contact_models,
                               slew, data, contact_datas, prox)
    # hinge values within π of their value at the reference (slides: as they are)
    ref, _ = machine._joint_values(mech.q_reference, np.zeros(mech.n))
    machine.nonlinear = [(j, None if pm.joints[j].shortname() == "JointModelPY" else float(r))
                         for j, r in zip(nonlinear, ref)]
    return machine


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
    joint_types = {"JointModelRX": "JointModelRX()", "JointModelPY": "JointModelPY()",
                   "JointModelRZ": "JointModelRZ()"}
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
