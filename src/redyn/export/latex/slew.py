"""The printed slewing base (issue 26): the swing drive's coordinate, the slew's rotation and
the module coordinates carried by it. Functions of ``equations.ExplicitEquations``
(``self``), which calls them while it builds.

The engine writes the dynamics of a slewing machine in the carriage frame U (mechanics/
plane.py): turning the whole machine about the fixed slew axis changes neither speeds nor
ωᵀIω, so M and C q̇ do not depend on ψ, and G does only through gravity turned into U
(not at all for a vertical axis). Every module's chain starts with the slew joint, so a
closed module's coordinates gain ψ in front: q_i' = [ψ, q_i], J_i' = [e_ψ; J_i],
H_i' = [0; H_i]; the front's bodies carry full 3 × 3 tensors and lateral centres of mass,
whose products of inertia and offsets couple the swing to the front (the entries of row
and column ψ of M, the centrifugal and Coriolis terms of C q̇).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from redyn.export.latex.definitions import Definition, Section
from redyn.export.latex.printer import LATEX_DIGITS, latex_name, tex_escape


def _vec(v) -> str:
    return "(" + ", ".join(f"{float(x):.{LATEX_DIGITS}g}" for x in np.asarray(v, float)) + ")"


def swing_notation(self, notation: Section, s) -> None:
    """d_k of the swing drive: the slew angle ψ itself (the drive's torque acts about the
    slew axis), and the slew's geometry in the notation's introduction."""
    mech = self.model.mechanism
    sl = mech.slew
    k = list(mech.actuators).index(sl.drive) + 1
    psi = latex_name(self.model.coordinate_names[sl.coordinate])
    notation.definitions.append(Definition(f"d_{k}", f"d_{{{k}}}",
                                           self.norm(s.q[sl.coordinate])))
    self._sym(f"d_{k}", f"d_{{{k}}}", None)
    self.swing = (k, sl.coordinate)
    n, ey, ez = (sl.frame[:, c] for c in range(3))
    gravity = ("parallel to it, so that $G$ does not depend on ${psi}$" if
               np.linalg.norm(np.cross(sl.axis, [0, 0, 1])) < 1e-12 else
               "turned into $U$ by $R_k({psi})^T$")
    notation.intro += (
        f" The carriage ({tex_escape(sl.carriage)}) slews by ${psi}$ about the axis "
        f"$k = {_vec(sl.axis)}$ through $S = {_vec(sl.point)}$ m of the base frame; its "
        f"frame $U$ is the base frame turned by $R_k({psi}) = \\cos {psi}\\, I + "
        f"\\sin {psi}\\, [k]_\\times + (1 - \\cos {psi})\\, k k^T$ (Rodrigues). The front "
        f"lives in the plane fixed in $U$ with origin $O = {_vec(sl.origin)}$ m, planar axes "
        f"$e_Y = {_vec(ey)}$, $e_Z = {_vec(ez)}$ and normal $n = e_Y \\times e_Z = "
        f"{_vec(n)}$ (the pins' axis): a planar point $[Y, Z]$ at lateral offset $x$ is "
        f"$p = S + R_k({psi})(O + x\\,n + Y e_Y + Z e_Z)$, and a body turned by $\\varphi$ "
        f"in the plane has the rotation $R_k({psi})\\,[n, e_Y, e_Z]\\,R_{{plane}}(\\varphi)$, "
        f"its tensor in the base frame $R I_b R^T$. Turning the whole machine about the fixed "
        f"slew axis changes neither the speeds nor $\\omega^T I \\omega$: the dynamics are "
        f"written in $U$, where $M$ and $C\\dot q$ do not depend on ${psi}$, with gravity "
        f"$-g$ along the base frame's $Z$, {gravity}. The swing drive "
        f"{tex_escape(sl.drive)} acts by its torque about $k$ on $d_{{{k}}} = {psi}$ "
        f"($J = e_{{{psi}}}$, $H = 0$). A body with a full inertia tensor (kg m$^2$, about "
        f"its centre of mass in its frame: $x$, $y$ in the plane, $z = n$; the carriage's "
        f"in $U$) has the parameters $I_{{j,ab}}$, its entries that are not zero in the "
        f"file, and $I_j = I_{{j,zz}}$; a cylinder's barrel and rod have "
        f"$\\mathrm{{diag}}(I_{{axial}}, I_j, I_j)$. The lateral centres of mass and the "
        f"axial moments enter as numbers.")


_ENTRIES = ((0, 0, "xx"), (1, 1, "yy"), (0, 1, "xy"), (0, 2, "xz"), (1, 2, "yz"))


def tensor_symbols(mech, bodies: dict) -> dict:
    """The full tensors of a slewing machine's links, dyad bodies and carriage as symbols:
    ``bodies`` ({name: (m_j, I_j)}, numbered) gets (m_j, T_j) with T_j (3, 3) SX, I_j at
    zz and a symbol I_j,ab for each entry not zero in the file; returns {name: [(SX, id,
    LaTeX, value kg m²)]} of those symbols."""
    files = {name: link.body.tensor for name, link in mech.links.items()}
    files.update({b.name: b.body.tensor for dyad in mech.dyads for b in dyad.bodies})
    files[mech.slew.carriage] = mech.slew.body.inertia
    out = {}
    for j, (name, (m_j, I_j)) in enumerate(bodies.items(), start=1):
        T = files.get(name)
        if T is None:
            continue
        T = np.asarray(T, float)
        S, out[name] = ca.SX.zeros(3, 3), []
        S[2, 2] = I_j
        for a, b, ab in _ENTRIES:
            if T[a, b] != 0:
                x = ca.SX.sym(f"I{ab}_{j}")
                S[a, b] = S[b, a] = x
                out[name].append((x, f"I{ab}_{j}", f"I_{{{j},{ab}}}", float(T[a, b])))
        bodies[name] = (m_j, S)
    return out


def carried_coordinates(self, i: int, mod, intro: str, coords_i: list) -> tuple[str, list]:
    """A closed module's section text and coordinates on the slewing base: its chain starts
    with the slew joint, q_i' = [ψ, q_i] (ψ is q's own, so printed as no rate of its own)."""
    psi = latex_name(self.model.coordinate_names[self.model.mechanism.slew.coordinate])
    if mod.kind == "links":
        sl = self.model.mechanism.slew
        return (intro + f" The carriage ({tex_escape(sl.carriage)}) is a body of this module: "
                f"its chain is the slew joint alone (axis $k$, coordinate ${psi}$), "
                "the chains of the front's links start with it."), coords_i
    return (intro + f" On the slewing base the chain starts with the slew joint: the module "
            f"coordinates are $[{psi}, q_{{{i}}}]$, $J_{{{i}}}$ gains the first row "
            f"$e_{{{psi}}}$ and $H_{{{i}}}$ a first entry $0$."), [None] + coords_i

