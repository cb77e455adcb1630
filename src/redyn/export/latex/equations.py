"""The explicit equations of a machine: the engine run on named masses, as printable definitions.

``explicit_equations(model)`` runs the engine (``mechanics.symbolic.build``) with the masses
m_j, inertias I_j of the bodies and gravity g as symbols; the geometry enters as numbers.
The result is the paper's Appendices A-C as sections of definitions: for every module D_i,
H_Ci, g_i (eq. 2, 8), for a cylinder module also J_i, H_i (eq. 9-10, 22-26), and the merged
model M, C q̇, G (eq. 12), each definition written in the quantities defined before it.

The module entries are the engine's expressions; the merged model is the engine's ``merge``
applied to the printed entries (each entry a named symbol), so M = Σ J_iᵀ D_i J_i reads in
them. The merge's rates q̇_i = J_i q̇, terms η_i = q̇ᵀ H_i q̇ and velocity terms
β_i = D_i η_i + q̇_iᵀ H_Ci q̇_i are written here as definitions and found inside its
C q̇ = Σ J_iᵀ β_i by common-subexpression elimination (``ca.cse`` shares equal subgraphs;
a term not found would be printed expanded, still exact). The cylinder modules' dynamics read
in their own coordinates q_i = [ϑ_k, d_k] — or, for a barrel pinned to a moving link,
q_i = [q, ϑ̄_k, d_k]: the closure's d_k and ϑ_k are named quantities, and its axis
u = (E − L)/d_k prints as (0, cos ϑ_k, sin ϑ_k) in D_i, H_Ci, g_i.
"""

from __future__ import annotations

import re

import casadi as ca
import numpy as np

from redyn.errors import InputError
from redyn.export.latex.algebra import Algebra, Evaluator, Normalizer
from redyn.export.latex.definitions import Definition, Section
from redyn.export.latex.dyads import dyad_notation, dyad_section
from redyn.export.latex.intermediates import name_intermediates
from redyn.export.latex.printer import LATEX_DIGITS, Piece, Printer, Style, latex_name, tex_escape
from redyn.export.latex.slew import carried_coordinates, swing_notation, tensor_symbols
from redyn.mechanics.model import Model
from redyn.mechanics.modules import ModuleDynamics
from redyn.mechanics.reduced import ModuleTerms, merge
from redyn.mechanics.screw import quadratic
from redyn.mechanics.symbolic import body_parameters, build, file_payload


def _shared(groups: list[list]) -> list[list]:
    """The SX matrices of ``groups`` with equal subexpressions shared across all of them
    (``ca.cse``); same nesting, same shapes."""
    exprs = [ca.SX(e) for grp in groups for e in grp]
    flat = ca.cse(ca.vertcat(*[ca.vec(e) for e in exprs]))
    offsets = np.cumsum([0] + [e.numel() for e in exprs]).tolist()
    parts = iter([ca.reshape(p, e.shape) for p, e in zip(ca.vertsplit(flat, offsets), exprs)])
    return [[next(parts) for _ in grp] for grp in groups]


class ExplicitEquations:
    """The explicit equations of a machine: sections of definitions over named atoms."""

    def __init__(self, model: Model):
        self.model = model
        self.alg = Algebra()
        self.norm = Normalizer(self.alg)
        self.order: dict[str, int] = {}
        self.sections: list[Section] = []
        self.parameters: dict[str, tuple[float, str, str]] = {}   # id -> (value, unit, body)
        self._build()
        self.printer = Printer(self.alg, self.order)
        name_intermediates(self)          # long roots and quotients named once (ρ_k)

    # -- naming --------------------------------------------------------------------------
    def _sym(self, id: str, latex: str, sx=None, angle=False, parameter=False) -> dict:
        p = self.alg.symbol(id, latex, angle=angle, parameter=parameter)
        self.order.setdefault(id, len(self.order))
        if sx is not None:
            for e in ([sx] if sx.numel() == 1 else [sx[i] for i in range(sx.numel())]):
                self.norm.name(e, p)
        return p

    def _parameter(self, sx, id: str, latex: str, value: float, unit: str, body: str) -> None:
        self._sym(id, latex, sx, parameter=True)
        self.parameters[id] = (float(value), unit, body)

    def _define(self, section: Section, id: str, latex: str, sx, grouping="",
                norm: Normalizer | None = None) -> dict:
        poly = (norm or self.norm)(sx)
        section.definitions.append(Definition(id, latex, poly, grouping))
        return poly

    def _entry(self, sec: Section, id: str, latex: str, sx, grouping: str,
               norm: Normalizer | None = None):
        """Print ``id = sx``; return what stands for it later: 0 if it is 0, the number if
        it is one, else a fresh SX symbol printed as ``id``."""
        if not self.alg.prune(self._define(sec, id, latex, sx, grouping, norm)):
            return 0
        if sx.is_constant():
            return sx
        x = ca.SX.sym(id)
        self._sym(id, latex, x)
        return x

    def _term(self, sec: Section, id: str, latex: str, sx) -> None:
        """Print ``id = sx`` and, from now on, the node sx (an SX scalar) as ``id``."""
        poly = self._define(sec, id, latex, sx)
        if sx.nnz() and not (sx.is_constant() or sx.is_symbolic()):
            self.norm.name(sx, self._sym(id, latex) if self.alg.prune(poly) else {})

    # -- building ------------------------------------------------------------------------
    def _build(self) -> None:
        model, mech = self.model, self.model.mechanism
        # Body parameters, numbered as the paper does: the links in file order, then the
        # barrel and rod of each cylinder; the engine runs on them.
        numbers = body_parameters(mech)
        bodies = {name: (ca.SX.sym(f"m_{j}"), ca.SX.sym(f"I_{j}"))
                  for j, name in enumerate(numbers, start=1)}
        # a slewing machine's full tensors: I_j,ab symbols beside I_j = I_j,zz
        tensors = tensor_symbols(mech, bodies) if mech.slew is not None else {}
        g = ca.SX.sym("g")
        # a payload with a mass: its symbol m_P (a massless one adds nothing to print)
        pl = mech.payload
        m_P = ca.SX.sym("m_P") if pl is not None and pl.mass != 0 else None
        payload = file_payload(mech, m_P) if m_P is not None else None
        s = build(mech, bodies, g, printable=True,     # dyad bodies turned by their φ_r
                  payload=payload)
        coords = model.coordinate_names
        for i, c in enumerate(coords):
            self._sym(_ident(c), latex_name(c), s.q[i], angle=True)
        for i, c in enumerate(coords):
            self._sym(f"{_ident(c)}_dot", latex_name(c, dot=True), s.qdot[i])
        for j, (name, (mass, inertia)) in enumerate(numbers.items(), start=1):
            m_j, I_j = bodies[name]
            self._parameter(m_j, f"m_{j}", f"m_{{{j}}}", mass, "kg", name)
            self._parameter(I_j if I_j.numel() == 1 else I_j[2, 2], f"I_{j}", f"I_{{{j}}}",
                            inertia, "kg m^2", name)
            for sx, id, latex, value in tensors.get(name, ()):
                self._parameter(sx, id, latex, value, "kg m^2", name)
        if m_P is not None:
            where = pl.point or ", ".join(f"{v:g}" for v in pl.com)
            self._parameter(m_P, "m_P", "m_{P}", pl.mass, "kg",
                            f"payload on {pl.body} at {where}")
        self._parameter(g, "g", "g", mech.gravity, "m/s^2", "gravity")

        # Cylinder lengths and angles: named quantities d_k, ϑ_k with their definitions.
        notation = Section("Notation and kinematics", "", kind="notation")
        self.sections.append(notation)
        dyad_notation(self, notation, s)     # first: the cylinders' d_k may read in E_j
        if mech.slew is not None:
            swing_notation(self, notation, s)   # the swing drive's d_k = ψ, the slew
        # d_k, ϑ_k of each cylinder, k its place among the actuators (as d of the model)
        self.cylinders = {}
        numbered = [(k, name) for k, name in enumerate(mech.actuators, start=1)
                    if name in mech.cylinders]
        closures = [s.closures[name] for _, name in numbered]
        for (k, name), cl in zip(numbered, closures):
            d_def, th_def = self.norm(cl.d), self.norm(cl.theta)
            N = self.norm(cl.d.dep(0)) if cl.d.is_op(ca.OP_SQRT) else None
            notation.definitions += [Definition(f"d_{k}", f"d_{{{k}}}", d_def),
                                     Definition(f"vartheta_{k}", f"\\vartheta_{{{k}}}", th_def)]
            self._sym(f"d_{k}", f"d_{{{k}}}", cl.d)
            self._sym(f"vartheta_{k}", f"\\vartheta_{{{k}}}", cl.theta, angle=True)
            if N is not None:
                self.alg.relations.append((f"d_{k}", N))
            self.cylinders[name] = k
        self._cylinder_values = ca.Function("cylinders", [s.q], [
            ca.vertcat(*[cl.d for cl in closures]), ca.vertcat(*[cl.theta for cl in closures])])
        # The module dynamics read in their own coordinates: the axis u = (0, cos ϑ, sin ϑ).
        self._own = self.norm.fork()
        for k, cl in zip(self.cylinders.values(), closures):
            vartheta = self.alg.atom_poly(f"vartheta_{k}")
            self._own.name(cl.u[1], self.alg.trig("c", vartheta))
            self._own.name(cl.u[2], self.alg.trig("s", vartheta))

        printed = []
        if len(s.modules) != len(mech.modules):
            raise InputError(
                f"the printed equations of '{mech.name}' need a module of explicit links: "
                f"its front has none, and the engine's module of the carriage "
                f"'{mech.slew.carriage}' alone is not printed; codegen, MJCF and simulate "
                "do support it")
        for i, (mod, term) in enumerate(zip(mech.modules, s.modules), start=1):
            sec, coords_i = self._module_section(i, mod)
            if mech.slew is not None:      # the chains start with the slew joint
                sec.intro, coords_i = carried_coordinates(self, i, mod, sec.intro, coords_i)
            self.sections.append(sec)
            printed.append((coords_i, self._module_equations(sec, i, term,
                                                             share=mod.kind in ("dyad",
                                                                                "stage"))))
        self._merged(printed, s.qdot)

    def _module_section(self, i: int, mod) -> tuple[Section, list]:
        """The section of module ``i`` and the LaTeX names of its coordinates q_i (None for
        a coordinate that is q_a itself)."""
        model, mech = self.model, self.model.mechanism
        coords = model.coordinate_names
        if mod.kind == "links":
            slides = [(name, mech.links[name]) for name in mod.links
                      if mech.links[name].slide is not None]
            text = ("The module is explicit in the coordinates $q$: "
                    "$q_{%d} = q$, $J_{%d} = I$, $H_{%d} = 0$." % (i, i, i))
            for name, link in slides:
                c = coords[int(np.flatnonzero(link.slide.coeffs)[0])]
                text += (f" Link {tex_escape(name)} slides on {tex_escape(link.parent or 'ground')}"
                         f": its chain ends in a prismatic joint along its line, coordinate "
                         f"${latex_name(c)}$ (m), a pure translation's twist (screw theory, "
                         "Table 2: $[G]_n = S_n$, and $S_m \\times S_n$ for each revolute "
                         "joint $m$ before it).")
            return Section(f"Module {mod.name}: links " + ", ".join(mod.links), text,
                           kind="module"), [latex_name(c) for c in coords]
        if mod.kind in ("dyad", "stage"):
            return dyad_section(self, i, mod)
        act, k = mech.actuators[mod.actuator], self.cylinders[mod.actuator]
        closure = (f"the closure at the rod eye gives $\\dot q_{{{i}}} = J_{{{i}}} "
                   f"\\dot q$ and $\\ddot q_{{{i}}} = J_{{{i}}} \\ddot q + \\dot q^T "
                   f"H_{{{i}}} \\dot q$ (eq. 9-10, 22-26).")
        if act.barrel_link is None:
            coords_i = [f"\\vartheta_{{{k}}}", f"d_{{{k}}}"]
            intro = (f"The R-P chain of cylinder {tex_escape(mod.actuator)} from its "
                     f"barrel pivot, in its own coordinates "
                     f"$q_{{{i}}} = [\\vartheta_{{{k}}}, d_{{{k}}}]^T$ (angle of the "
                     f"cylinder axis and pin-to-pin length); " + closure)
        elif act.barrel_link not in mech.links:        # on a dyad body or a stage
            rel = f"\\bar{{\\vartheta}}_{{{k}}}"
            coords_i = self._dyad_coords[act.barrel_link] + [rel, f"d_{{{k}}}"]
            named = ", ".join(x for x in coords_i if x is not None)
            intro = (f"The barrel of cylinder {tex_escape(mod.actuator)} is pinned to "
                     f"{tex_escape(act.barrel_link)}, a body a dyad places, so its chain is "
                     f"that body's followed by the R-P pair at the barrel pivot; the module "
                     f"coordinates are $q_{{{i}}} = [{named}]^T$, with ${rel}$ the axis "
                     f"angle relative to {tex_escape(act.barrel_link)} and $d_{{{k}}}$ the "
                     "pin-to-pin length; " + closure)
        else:
            rel = f"\\bar{{\\vartheta}}_{{{k}}}"
            coords_i = [None] * model.n + [rel, f"d_{{{k}}}"]
            host = tex_escape(act.barrel_link)
            a, b = mech.links[act.barrel_link].angle
            q_i = ", ".join([latex_name(c) for c in coords] + [rel, f"d_{{{k}}}"])
            intro = (f"The barrel of cylinder {tex_escape(mod.actuator)} is pinned to "
                     f"the moving link {host}, so its chain is the joints of link "
                     f"{host} followed by the R-P pair at the barrel pivot; the module "
                     f"coordinates are $q_{{{i}}} = [{q_i}]^T$, with "
                     f"${rel} = \\vartheta_{{{k}}} - \\alpha_{{\\mathrm{{{host}}}}}$ "
                     f"the axis angle relative to {host} (absolute angle "
                     f"$\\alpha_{{\\mathrm{{{host}}}}} = {_angle_latex(a, b, coords)}$) "
                     f"and $d_{{{k}}}$ the pin-to-pin length. The entries are written "
                     f"in $q$ and the absolute $\\vartheta_{{{k}}}$, $d_{{{k}}}$. The "
                     f"first {model.n} module coordinates are $q$ itself: $J_{{{i}}} = "
                     f"[I; J_{{\\vartheta d}}]$, $H_{{{i},c}} = 0$ for $c \\le "
                     f"{model.n}$; " + closure)
        return Section(f"Module {mod.name}: cylinder {mod.actuator}", intro,
                       kind="module"), coords_i

    def _module_equations(self, sec: Section, i: int, term: ModuleTerms,
                          share: bool = False) -> ModuleTerms:
        """Print D_i, H_Ci, g_i (and J_i, H_i) of the engine's module ``term``; returns the
        module with every entry replaced by what stands for it (``_entry``). ``share``: a
        dyad's J_i, H_i also carry the bodies placed on it (a cylinder whose eye is on the
        rocker), so their entries print as J_i, H_i there too."""
        dyn, n, own = term.dynamics, self.model.n, self._own
        ni = dyn.D.shape[0]
        D = self._symmetric(sec, f"D{i}_", f"D_{{{i},", dyn.D, "parameters", own)
        H_C = [self._symmetric(sec, f"HC{i}_{c + 1}", f"H_{{C{i},{c + 1}", dyn.H_C[c],
                               "parameters", own) for c in range(ni)]
        g = ca.SX(ni, 1)
        for a in range(ni):
            g[a] = self._entry(sec, f"g{i}_{a + 1}", f"g_{{{i},{a + 1}}}", dyn.g[a],
                               "parameters", own)
        if term.H is None:                 # a module in q itself: J_i = I, H_i = 0
            return ModuleTerms(term.name, ModuleDynamics(D, H_C, g), term.J, None)
        J = ca.SX(ni, n)
        for a in range(ni):
            for j in range(n):
                J[a, j] = self._entry(sec, f"J{i}_{a + 1}{j + 1}", f"J_{{{i},{a + 1}{j + 1}}}",
                                      term.J[a, j], "denominator")
                if share:
                    self._name_node(term.J[a, j], f"J{i}_{a + 1}{j + 1}")
        H = [self._symmetric(sec, f"H{i}_{c + 1}", f"H_{{{i},{c + 1}", term.H[c], "denominator")
             for c in range(ni)]
        for c in range(ni if share else 0):
            for a in range(n):
                for b in range(n):
                    self._name_node(term.H[c][a, b], f"H{i}_{c + 1}{min(a, b) + 1}{max(a, b) + 1}")
        return ModuleTerms(term.name, ModuleDynamics(D, H_C, g), J, H)

    def _name_node(self, sx, id: str) -> None:
        """From now on, print the SX scalar ``sx`` as the defined quantity ``id``."""
        if id in self.alg.atoms and not (sx.is_constant() or sx.is_symbolic()):
            self.norm.name(sx, self.alg.atom_poly(id))

    def _symmetric(self, sec: Section, id_head: str, latex_head: str, X, grouping: str,
                   norm: Normalizer | None = None) -> ca.SX:
        """Print the upper triangle of the symmetric matrix X, entry (a, b) as
        ``<id_head>ab`` (LaTeX ``<latex_head>ab}``); returns the matrix of stand-ins."""
        size = X.shape[0]
        S = ca.SX(size, size)
        for a in range(size):
            for b in range(a, size):
                S[a, b] = S[b, a] = self._entry(sec, f"{id_head}{a + 1}{b + 1}",
                                                f"{latex_head}{a + 1}{b + 1}}}", X[a, b],
                                                grouping, norm)
        return S

    def _merged(self, printed: list, qdot: ca.SX) -> None:
        """M, C q̇, G by the engine's merge (eq. 12) of the printed modules, and the merge's
        rates q̇_i = J_i q̇, terms η_i = q̇ᵀ H_i q̇ and β_i = D_i η_i + q̇_iᵀ H_Ci q̇_i, found
        in its C q̇ = Σ J_iᵀ β_i by sharing equal subexpressions."""
        n = self.model.n
        sec = Section("Merged model", "By virtual work (eq. 5-6, 11-12): $M = \\sum_i J_i^T D_i "
                      "J_i$, $C\\dot q = \\sum_i J_i^T \\beta_i$ and $G = \\sum_i J_i^T g_i$, "
                      "with the module rates $\\dot q_i = J_i \\dot q$, the terms "
                      "$\\eta_i = \\dot q^T H_i \\dot q$ and the module velocity terms "
                      "$\\beta_i = D_i \\eta_i + \\dot q_i^T H_{Ci} \\dot q_i$.", kind="merged")
        terms = [t for _, t in printed]
        rates = []
        for t in terms:
            qd = ca.mtimes(t.J, qdot)
            if t.H is None:
                rates.append([qd, t.dynamics.bias(qd)])
            else:
                eta = quadratic(t.H, qdot)
                rates.append([qd, t.dynamics.bias(qd) + ca.mtimes(t.dynamics.D, eta), eta])
        *rates, (M, Cqd, G) = _shared(rates + [list(merge(terms, qdot))])
        for i, ((coords_i, t), (qd, beta, *eta)) in enumerate(zip(printed, rates), start=1):
            ni = t.dynamics.D.shape[0]
            if eta:
                for a in range(ni):
                    if coords_i[a] is None:      # a module coordinate that is q_a itself
                        continue
                    head, _, sub = coords_i[a].partition("_")
                    lx = f"\\dot{{{head}}}_{sub}" if sub else f"\\dot{{{head}}}"
                    self._term(sec, f"qd{i}_{a + 1}", lx, qd[a])
                for a in range(ni):
                    self._term(sec, f"eta{i}_{a + 1}", f"\\eta_{{{i},{a + 1}}}", eta[0][a])
            for a in range(ni):
                self._term(sec, f"beta{i}_{a + 1}", f"\\beta_{{{i},{a + 1}}}", beta[a])
        for a in range(n):
            for b in range(a, n):
                self._define(sec, f"M_{a + 1}{b + 1}", f"M_{{{a + 1}{b + 1}}}", M[a, b])
        for a in range(n):
            self._define(sec, f"Cqd_{a + 1}", f"(C\\dot q)_{{{a + 1}}}", Cqd[a])
        for a in range(n):
            self._define(sec, f"G_{a + 1}", f"G_{{{a + 1}}}", G[a])
        self.sections.append(sec)

    # -- numbers -------------------------------------------------------------------------
    def base_values(self, q, qdot=None) -> dict[str, float]:
        """Values of the named base quantities at (q, q̇): coordinates, rates, parameters and
        the cylinder lengths and angles (the closures' d and θ)."""
        model = self.model
        q = np.asarray(q, float)
        qdot = np.zeros(model.n) if qdot is None else np.asarray(qdot, float)
        vals = {k: v for k, (v, _, _) in self.parameters.items()}
        for i, c in enumerate(model.coordinate_names):
            vals[_ident(c)] = float(q[i])
            vals[f"{_ident(c)}_dot"] = float(qdot[i])
        d, theta = (np.array(x).ravel() for x in self._cylinder_values(q))
        for c, k in enumerate(self.cylinders.values()):
            vals[f"d_{k}"], vals[f"vartheta_{k}"] = float(d[c]), float(theta[c])
        if model.mechanism.slew is not None:      # the swing drive's d_k = ψ
            k, a = self.swing
            vals[f"d_{k}"] = float(q[a])
        phi, pins, steps = (np.array(x).ravel() for x in self._dyad_values(q))
        for r in self.dyad_bodies.values():
            vals[f"varphi_{r}"] = float(phi[r - 1])
        for j in range(len(pins) // 2):
            vals[f"Ey_{j + 1}"], vals[f"Ez_{j + 1}"] = float(pins[2 * j]), float(pins[2 * j + 1])
        vals.update(zip(self._steps, (float(x) for x in steps)))
        for d in self.sections[0].definitions:     # the notation's named intermediates ρ_k
            if d.id.startswith("rho_"):
                vals[d.id] = Evaluator(self.alg, vals).poly(d.poly)
        return vals

    def evaluate(self, q, qdot=None, values: dict | None = None) -> dict[str, float]:
        """Every definition's value at (q, q̇), each computed from its printed terms, in order,
        with the named quantities it uses (``values`` overrides the base values)."""
        base = self.base_values(q, qdot)
        base.update(values or {})
        out = {}
        defined_before = {d.id for d in self.sections[0].definitions}
        for sec in self.sections:
            for d in sec.definitions:
                ev = Evaluator(self.alg, {**base, **{k: v for k, v in out.items()
                                                     if k not in defined_before}})
                out[d.id] = ev.poly(d.poly)
        return out

    def definitions(self) -> list[Definition]:
        return [d for sec in self.sections for d in sec.definitions]

    def _print(self, definition: Definition, how, style: str):
        self.printer.expand = definition.expand or None
        try:
            return how(definition.poly, Style(style), definition.grouping)
        finally:
            self.printer.expand = None

    def text(self, definition: Definition) -> str:
        """The right-hand side as a plain expression, full precision (for checking)."""
        return self._print(definition, self.printer.poly, "text")

    def names(self) -> list[str]:
        """Every name that the plain-text expressions use."""
        return [a.id for a in self.alg.atoms.values() if a.kind == "sym"]

    def pieces(self, definition: Definition, style: str = "latex") -> list[Piece]:
        return self._print(definition, self.printer.units, style)

    def latex(self, definition: Definition, style: str = "latex") -> str:
        """The right-hand side as LaTeX on one line."""
        return self._print(definition, self.printer.poly, style)


_RESERVED = re.compile(r"(e|pi|t|g|(m|I|Ixx|Iyy|Ixy|Ixz|Iyz|d|vartheta|varphi|Ey|Ez|Ay|Az|By|Bz|c|h|lambda|cosalpha|sinalpha|rho)_\d+|(D|HC|J|H|qd|eta|beta|M|Cqd|G)\d*_\d+)$")


def _ident(name: str) -> str:
    """A coordinate's name as an identifier that no other quantity of the equations uses."""
    out = re.sub(r"\W", "_", name)
    if not out or out[0].isdigit() or _RESERVED.match(out) or out.endswith("_dot"):
        out = f"q_{out}"
    return out


def _angle_latex(a, b: float, coords) -> str:
    """A link's absolute angle a·q + b (b in rad) as LaTeX."""
    terms = [(float(x), latex_name(c)) for c, x in zip(coords, a) if x != 0]
    if b or not terms:
        terms.append((float(b), ""))
    out = ""
    for j, (x, name) in enumerate(terms):
        mag = f"{abs(x):.{LATEX_DIGITS}g}" if (abs(x) != 1 or not name) else ""
        body = f"{mag}\\,{name}" if (mag and name) else mag + name
        out += ("-" if x < 0 else "") + body if j == 0 else f" {'-' if x < 0 else '+'} {body}"
    return out


def explicit_equations(model: Model) -> ExplicitEquations:
    """The explicit equations of ``model`` (printable, evaluable)."""
    return ExplicitEquations(model)
