"""The printed dyads (DESIGN.md 3b): the named steps of each dyad's closed form in the
notation section, and the section of a dyad module with its coordinates q_i. Functions of
``equations.ExplicitEquations`` (``self``), which calls them while it builds."""

from __future__ import annotations

import casadi as ca

from redyn.export.latex.definitions import Definition, Section
from redyn.export.latex.printer import latex_name, tex_escape
from redyn.mechanics.stage import Stage


def dyad_notation(self, notation, s) -> None:
    """The closed form of each dyad j as named steps (DESIGN.md 3b): for an RRR dyad its
    outer pins A_j, B_j, their distance c_j and the angle α_j at A_j (cos α_j = (a² +
    c_j² − b²)/(2 a c_j)), then the inner pin E_j = A_j + a (cos α_j u + σ sin α_j u⊥);
    for an RRP dyad the rod's pin A_j, its distance h_j from the slider's line and the
    slider's place λ_j on it, then E_j. Then the absolute angles φ_r (rad) of the dyad
    bodies, numbered in closing order. Each step is a named quantity with its
    definition in the steps before it (m, base frame)."""
    place, angles, pins, steps = s.placement, [], [], []
    self.dyad_bodies: dict[str, int] = {}

    def step(id: str, latex: str, sx) -> None:
        if sx.is_constant():
            return
        notation.definitions.append(Definition(id, latex, self.norm(sx)))
        self._sym(id, latex, sx)
        steps.append((id, sx))

    def body_angle(body) -> None:
        """φ_r of a dyad body or stage, numbered in placing order."""
        r = len(self.dyad_bodies) + 1
        phi = place.angle[body.name]
        notation.definitions.append(
            Definition(f"varphi_{r}", f"\\varphi_{{{r}}}", self.norm(phi)))
        self._sym(f"varphi_{r}", f"\\varphi_{{{r}}}", phi, angle=True)
        self.dyad_bodies[body.name] = r
        angles.append(phi)

    for j, dyad in enumerate(self.model.mechanism.dyads, start=1):
        if isinstance(dyad, Stage):          # no closure of its own: its angle only
            body_angle(dyad.bodies[0])
            continue
        parts = place.parts[dyad.name]
        if dyad.guide is None:
            step(f"c_{j}", f"c_{{{j}}}", parts["c"])
            if parts["c"].is_op(ca.OP_SQRT) and not parts["c"].is_constant():
                self.alg.relations.append((f"c_{j}", self.norm(parts["c"].dep(0))))
            step(f"cosalpha_{j}", f"\\cos\\alpha_{{{j}}}", parts["cos"])
            step(f"sinalpha_{j}", f"\\sin\\alpha_{{{j}}}", parts["sin"])
        else:
            step(f"h_{j}", f"h_{{{j}}}", parts["h"])
            step(f"lambda_{j}", f"\\lambda_{{{j}}}", parts["s"])
        E = place.inner[dyad.name]
        for c, axis in enumerate("yz"):
            notation.definitions.append(
                Definition(f"E{axis}_{j}", f"E_{{{j},{axis}}}", self.norm(E[c])))
        for c, axis in enumerate("yz"):
            self._sym(f"E{axis}_{j}", f"E_{{{j},{axis}}}", E[c])
        pins += [E[0], E[1]]
        for body in dyad.bodies:
            body_angle(body)
    self._steps = [id for id, _ in steps]
    self._dyad_values = ca.Function("dyads", [s.q], [
        ca.vertcat(*angles), ca.vertcat(*pins), ca.vertcat(*[x for _, x in steps])])


def dyad_section(self, i: int, mod):
    """A dyad module: q_i = [q_pre, own joints], after the coordinates of the chain
    that carries the host of its first joint. RRR: the own joints are the angles at the
    first outer pin (body 1 relative to the host) and at the inner pin (body 2 relative
    to body 1); RRP: the slider's place s on its guide and the rod's angle relative to
    the slider."""
    mech = self.model.mechanism
    dyad = next(d for d in mech.dyads if d.name == mod.name)
    if isinstance(dyad, Stage):
        return _stage_section(self, i, dyad)
    (b1, b2), ((h1, pa, _), (h2, pb, _)), (e1, _) = dyad.bodies, dyad.outer, dyad.inner
    r1, r2 = self.dyad_bodies[b1.name], self.dyad_bodies[b2.name]
    self._dyad_coords = getattr(self, "_dyad_coords", {})
    rrp = dyad.guide is not None
    own = ([f"s_{{{r2}}}", f"\\bar{{\\varphi}}_{{{r1}}}"] if rrp else
           [f"\\bar{{\\varphi}}_{{{r1}}}", f"\\bar{{\\varphi}}_{{{r2}}}"])
    base = h2 if rrp else h1                # the host the chain (k) starts from
    if base == "ground":
        pre, pre_text = [], ""
    elif base in mech.links:
        pre = [None] * self.model.n
        pre_text = (f"the joints of link {tex_escape(base)} (the first {self.model.n} "
                    f"module coordinates are $q$ itself, $J_{{{i}}} = [I; J_{{own}}]$), ")
    else:                                   # a body of an earlier dyad: its chain
        pre = self._dyad_coords[base]
        pre_text = f"the chain of dyad body {tex_escape(base)}, "
    coords_i = pre + own
    # both bodies' carriers run on the whole of q_i (kinematics.BodyChain: J_k, H_k)
    self._dyad_coords[b1.name] = self._dyad_coords[b2.name] = coords_i
    named = [c for c in coords_i if c is not None] or own
    closure = ("by $J_{own} = G_{own}^{-1}(J_E^{(1)} - G_{pre} P)$ (DESIGN 3b, "
               "eq. 22-26); the entries are written in $q$ and the $\\varphi_{r}$.")
    if rrp:
        g1, g2 = (tex_escape(g) for g in dyad.guide)
        intro = (f"The RRP dyad of the rod {tex_escape(b1.name)} (body "
                 f"$\\varphi_{{{r1}}}$), pinned at {tex_escape(pa)} to "
                 f"{tex_escape(h1)}, and the slider {tex_escape(b2.name)} (body "
                 f"$\\varphi_{{{r2}}}$), which runs on the line {g1}$\\to${g2} of "
                 f"{tex_escape(h2)}; they are pinned to each other at {tex_escape(e1)}. "
                 f"Its chain runs through {pre_text}the prismatic joint of the slider "
                 f"and the joint at {tex_escape(e1)}; the module coordinates are "
                 f"$q_{{{i}}} = [{', '.join(named)}]^T$, with ${own[0]}$ (m) the "
                 f"slider's place along its line and ${own[1]}$ (rad) the angle of "
                 f"{tex_escape(b1.name)} relative to the slider; $\\varphi_{{r}}$ are "
                 f"the bodies' absolute angles. The closure at {tex_escape(pa)} gives "
                 f"$J_{{{i}}}$, $H_{{{i}}}$ " + closure)
    else:
        hosts = " and ".join(f"{tex_escape(h)}" for h in (h1, h2))
        intro = (f"The RRR dyad of {tex_escape(b1.name)} (body $\\varphi_{{{r1}}}$) and "
                 f"{tex_escape(b2.name)} (body $\\varphi_{{{r2}}}$), pinned at "
                 f"{tex_escape(pa)} and {tex_escape(pb)} to {hosts} and to each other at "
                 f"{tex_escape(e1)}. Its chain runs through {pre_text}the joint at "
                 f"{tex_escape(pa)} and the joint at {tex_escape(e1)}; the module "
                 f"coordinates are $q_{{{i}}} = [{', '.join(named)}]^T$ (rad), with "
                 f"${own[0]}$ the angle of {tex_escape(b1.name)} relative to "
                 f"{tex_escape(h1)} and ${own[1]}$ that of {tex_escape(b2.name)} relative "
                 f"to {tex_escape(b1.name)}; $\\varphi_{{r}}$ are the bodies' absolute "
                 f"angles. The closure at {tex_escape(pb)} gives $J_{{{i}}}$, $H_{{{i}}}$ "
                 + closure)
    return Section(f"Module {mod.name}: dyad {b1.name}, {b2.name}", intro,
                   kind="module"), coords_i


def _stage_section(self, i: int, st: Stage):
    """A stage module (mechanics/stage.py): q_i = [its host's chain coordinates, its own
    coordinate], J_i = [J_host; e_c], H_i = [H_host; 0]."""
    body, host = st.bodies[0], st.host
    r = self.dyad_bodies[body.name]
    self._dyad_coords = getattr(self, "_dyad_coords", {})
    if st.joint == "W":
        coords_i = self._dyad_coords[host]
        self._dyad_coords[body.name] = coords_i
        named = ", ".join(x for x in coords_i if x is not None)
        intro = (f"The body {tex_escape(body.name)} (body $\\varphi_{{{r}}}$) is welded to "
                 f"{tex_escape(host)}, a body a dyad places: it rides on that body's chain, "
                 f"$q_{{{i}}} = [{named}]^T$, $J_{{{i}}} = J_{{host}}$, "
                 f"$H_{{{i}}} = H_{{host}}$.")
        return Section(f"Module {st.name}: {body.name} welded to {host}", intro,
                       kind="module"), coords_i
    c = latex_name(self.model.coordinate_names[st.coordinate])
    coords_i = self._dyad_coords[host] + [c]
    self._dyad_coords[body.name] = coords_i
    named = ", ".join(x for x in coords_i if x is not None)
    joint = (f"the prismatic joint along the line {tex_escape(st.line[0])}$\\to$"
             f"{tex_escape(st.line[1])} of {tex_escape(host)} (a pure translation's twist, "
             f"${c}$ in m from {tex_escape(st.line[1])})" if st.joint == "P" else
             f"the revolute joint at {tex_escape(st.host_point)} on {tex_escape(host)} "
             f"(${c}$ in rad, relative to {tex_escape(host)})")
    intro = (f"The stage {tex_escape(body.name)} (body $\\varphi_{{{r}}}$) rides on "
             f"{tex_escape(host)}, a body a dyad places: its chain is that of "
             f"{tex_escape(host)} followed by {joint}. The module coordinates are "
             f"$q_{{{i}}} = [{named}]^T$, so $J_{{{i}}} = [J_{{host}}; e^T]$ and "
             f"$H_{{{i}}} = [H_{{host}}; 0]$ (no closure of its own).")
    return Section(f"Module {st.name}: stage {body.name} on {host}", intro,
                   kind="module"), coords_i
