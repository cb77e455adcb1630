"""The hydraulic drives in print: the equations of the parts the model file chose (fluid,
supply, and per cylinder its chambers, friction, valve and spool), with the file's numbers.

Each formula is built twice from the same numbers: as LaTeX for the document and as a
plain redyn.expr expression (``Formula.plain``, of the names in ``Formula.names``) that
the tests evaluate against the library's own parts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from redyn.export.latex.printer import tex_escape
from redyn.hydraulics.build import EDGE_DIRECTIONS
from redyn.hydraulics.names import hydraulic_parameters
from redyn.hydraulics.pump_relief import RELIEF_BAND


@dataclass(frozen=True)
class Formula:
    """One printed formula: ``latex`` (an equation, for align*), ``plain`` the same
    right-hand side for redyn.expr in the variables ``names``; ``key`` names what it is
    ("lift.valve.PA", "fluid", "lift.friction", "supply.relief")."""

    key: str
    latex: str
    plain: str
    names: tuple[str, ...]


def num(x: float) -> str:
    """x in LaTeX, 6 significant digits: 6\\times 10^{-6}."""
    mant, _, exp = f"{x:.6g}".partition("e")
    return f"{mant}\\times 10^{{{int(exp)}}}" if exp else mant


def formulas(model) -> list[Formula]:
    """The hydraulic formulas of ``model`` with its nominal parameter values."""
    mech = model.mechanism
    if mech.supply is None:
        return []
    v, sup, out = hydraulic_parameters(mech), mech.supply, []
    out += _fluid(sup, v)
    if sup.source is not None and sup.source.kind == "pump_relief":
        qp, pcr, ov = (v[f"supply.{k}"] for k in ("pump_flow", "relief_setting",
                                                   "relief_override"))
        w = RELIEF_BAND
        ramp = (f"(min(max(p - {pcr!r}, 0), {w!r})^2/(2*{w!r}) + max(p - {pcr!r} - {w!r}, 0))")
        out.append(Formula("supply.relief", f"Q_r(p_s) = {num(qp / ov)}\\,"
                           f"\\mathrm{{ramp}}_{{{num(w)}}}(p_s - {num(pcr)})",
                           f"{qp / ov!r}*{ramp}", ("p",)))
    for name, act in mech.actuators.items():
        h = act.hydraulics
        out.append(_friction(name, h, v))
        if h.valve is not None and h.valve.kind == "4/3":
            for edge, data in h.valve.data["edges"].items():
                out.append(_edge(name, edge, data, v))
        if h.valve is not None and h.valve.kind == "servo":
            out.append(_servo(name, v))
        spool = _spool(name, h, v)
        if spool is not None:
            out.append(spool)
    return out


def _spool(name, h, v) -> Formula | None:
    """The spool's law, x_v' (first order) or x_v'' (second order), of x = x_v, y = x_v'
    and the input u [V]; None without spool dynamics."""
    order = h.spool_order
    if not order:
        return None
    w, kv = 2 * math.pi * v[f"{name}.valve.spool_bandwidth"], v[f"{name}.valve.valve_gain"]
    if order == 1:
        return Formula(f"{name}.spool", f"\\dot x_v = {num(w)}\\,({num(kv)}\\,u - x_v)",
                       f"{w!r}*({kv!r}*u - x)", ("u", "x"))
    z = v[f"{name}.valve.spool_damping"]
    return Formula(f"{name}.spool", f"\\ddot x_v = {num(w * w)}\\,({num(kv)}\\,u - x_v) - "
                   f"{num(2 * z * w)}\\,\\dot x_v",
                   f"{w * w!r}*({kv!r}*u - x) - {2 * z * w!r}*y", ("u", "x", "y"))


def _load_sensing(v) -> list[str]:
    """The load-sensing pump's regulator and unloading valve, in LaTeX (load_sensing.py)."""
    s = lambda k: num(v[f"supply.{k}"])
    return [r"\begin{align*}",
            (f"  p_{{LS}} &= \\max(P_T, \\max_i(P_T + a_i (P_{{port,i}} - P_T))), \\quad "
             f"e = (\\mathrm{{min}}_{{{s('regulator_band')}}}(p_{{LS}} + {s('margin')}, "
             f"{s('max_pressure')}) - p_s)/{s('regulator_band')} \\\\"),
            (f"  Q_p &= {s('flow_limit')}\\,\\mathrm{{sat}}(\\mathrm{{ramp}}(e)), \\quad "
             f"Q_u = {s('unloading_flow')}\\,\\mathrm{{sat}}(\\mathrm{{ramp}}(-e)), \\quad "
             f"\\dot p_s = \\frac{{\\beta_e(p_s)}}{{{s('line_volume')}}}(Q_p - Q_u - "
             f"\\sum_i Q_{{P,i}})"),
            r"\end{align*}"]


def _orifice_law(h, v, name) -> str:
    """The flow law of the cylinder's valve edges, as the circuit uses it (LaTeX)."""
    if h.valve is None or h.valve.kind == "pressure_compensated":
        return ("$Q = g(x_v)\\sqrt{2/\\rho}\\,r(\\Delta p)$, $g$ the flow gain, the meter-in "
                "$\\Delta p$ held by the compensator")
    if h.valve.kind == "servo":
        return "$Q = K\\,\\mathrm{sat}_0^1(\\pm x_v)\\,r(\\Delta p)$ per edge"
    forms = {d["form"] for d in h.valve.data["edges"].values()}
    laws = []
    if "area" in forms:
        cd = v[f"{name}.valve.discharge_coefficient"]
        laws.append(f"$Q_k = {num(cd)}\\,A_k(x_v)\\sqrt{{2/\\rho}}\\,r(\\Delta p_k)$ (edges "
                    "given by area)")
    if "flow_gain" in forms:
        laws.append("$Q_k = K_k(x_v)\\,r(\\Delta p_k)$ (edges given by flow gain)")
    return ", ".join(laws)


def _fluid(sup, v) -> list[Formula]:
    part = sup.fluid
    if part is None:
        return [Formula("fluid", f"\\beta_e(p) = {num(v['bulk_modulus'])}",
                        repr(v["bulk_modulus"]), ("p",))]
    f = lambda k: v[f"fluid.{k}"]
    if part.kind == "constant":
        return [Formula("fluid", f"\\beta_e(p) = {num(f('bulk_modulus'))}",
                        repr(f("bulk_modulus")), ("p",))]
    if part.kind == "entrained_air":
        b, a, n = f("bulk_modulus"), f("air_fraction"), f("polytropic_exponent")
        pa = part.data["atmospheric_pressure"]
        r = f"({a / (1 - a)!r}*({pa!r}/max(p, {pa / 100!r}))^(1/{n!r}))"
        return [Formula("fluid", f"\\beta_e(p) = {num(b)}\\,\\frac{{1 + r(p)}}{{1 + r(p)\\,"
                        f"{num(b)}/({num(n)}\\,p)}},\\quad r(p) = {num(a / (1 - a))}\\,"
                        f"({num(pa)}/p)^{{1/{num(n)}}}",
                        f"{b!r}*(1 + {r})/(1 + {r}*{b!r}/({n!r}*max(p, {pa / 100!r})))",
                        ("p",))]
    if part.kind == "formula":
        law = part.data["law"]
        return [Formula("fluid", f"\\beta_e(p) = \\mathtt{{{tex_escape(law)}}},\\ "
                        f"{num(part.data['p_min'])} \\leq p \\leq {num(part.data['p_max'])}",
                        law, ("p",))]
    xs, ys = part.data["pressures"], part.data["values"]
    knots = ", ".join(f"({num(x)}, {num(y)})" for x, y in zip(xs, ys))
    return [Formula("fluid", f"\\beta_e(p) = \\mathrm{{interp}}(p;\\ {knots})", "", ("p",))]


def _friction(name, h, v) -> Formula:
    a = lambda k: v[f"{name}.{k}"]
    vs = 1e-3
    beta = a("viscous_friction")
    if h.friction == "viscous":
        return Formula(f"{name}.friction", f"F_f(\\dot d) = {num(beta)}\\,\\dot d",
                       f"{beta!r}*v", ("v",))
    fc = a("coulomb_friction")
    latex = f"F_f(\\dot d) = {num(fc)}\\tanh(\\dot d/{num(vs)}) + {num(beta)}\\,\\dot d"
    plain = f"{fc!r}*tanh(v/{vs!r}) + {beta!r}*v"
    if h.friction == "stribeck":
        fs, vst = a("static_friction"), a("stribeck_velocity")
        latex += (f" + {num(fs - fc)}\\,e^{{-(\\dot d/{num(vst)})^2}}"
                  f"\\tanh(\\dot d/{num(vs)})")
        plain += f" + {fs - fc!r}*exp(-(v/{vst!r})^2)*tanh(v/{vs!r})"
    return Formula(f"{name}.friction", latex, plain, ("v",))


def _edge(name, edge, data, v) -> Formula:
    """A_k(x_v) of one 4/3 edge, or its flow gain K_k(x_v)."""
    sign = EDGE_DIRECTIONS[edge]
    s = "x_v" if sign > 0 else "(-x_v)"
    sp = "x" if sign > 0 else "(-x)"
    sym = "A" if data["form"] == "area" else "K"
    if data["shape"] == "table":
        knots = ", ".join(f"({num(x)}, {num(y)})" for x, y in zip(data["x"], data["y"]))
        return Formula(f"{name}.valve.{edge}", f"{sym}_{{{edge}}}(x_v) = \\mathrm{{interp}}"
                       f"({s};\\ {knots})", "", ("x",))
    size, ov = v[f"{name}.valve.{edge}.{data['form']}"], v[f"{name}.valve.{edge}.overlap"]
    shifted = s if ov == 0 else f"({s} {'-' if ov > 0 else '+'} {num(abs(ov))})/{num(1 - ov)}"
    sig_l = f"\\sigma_{{{edge}}} = \\mathrm{{sat}}_0^1\\left({shifted}\\right)"
    sig_p = f"sat(({sp} - {ov!r})/{1 - ov!r}, 0, 1)"
    coeffs = data.get("coefficients", (1.0,))
    if coeffs == (1.0,):
        return Formula(f"{name}.valve.{edge}", f"{sym}_{{{edge}}}(x_v) = {num(size)}\\,"
                       f"\\sigma_{{{edge}}},\\quad {sig_l}", f"{size!r}*{sig_p}", ("x",))
    poly_l = " + ".join(f"{num(c)}\\,\\sigma_{{{edge}}}" + (f"^{{{k + 1}}}" if k else "")
                        for k, c in enumerate(coeffs))
    poly_p = " + ".join(f"{c!r}*{sig_p}^{k + 1}" for k, c in enumerate(coeffs))
    return Formula(f"{name}.valve.{edge}",
                   f"{sym}_{{{edge}}}(x_v) = {num(size)}\\,({poly_l}),\\quad {sig_l}",
                   f"{size!r}*({poly_p})", ("x",))


def _servo(name, v) -> Formula:
    """The flow gain K_A [m³/(s Pa^0.5)] of a servo valve's port-A edges."""
    qn, dpn = v[f"{name}.valve.rated_flow"], v[f"{name}.valve.rated_pressure_drop"]
    k = qn / (dpn / 2) ** 0.5
    return Formula(f"{name}.valve.K_A", f"K_A = Q_N/\\sqrt{{\\Delta p_N/2}} = {num(k)},\\quad"
                   f" Q_{{PA}} = K_A\\,\\mathrm{{sat}}_0^1(x_v)\\,r(p_s - P_1)",
                   f"{k!r}", ())


def hydraulics_section(model) -> list[str]:
    """The LaTeX of the section "Hydraulic drives" (empty without [hydraulics])."""
    mech = model.mechanism
    if mech.supply is None:
        return []
    out = [r"\section{Hydraulic drives}",
           ("Per cylinder (paper eq.~30--31), chamber 1 the cap side, 2 the rod side, "
           "$x = d - s_{min}$, $V_1 = V_{01} + A_1 x$, $V_2 = V_{02} + A_2(s - x)$, valve "
           "flows $q_a$, $q_b$ into the chambers (SI units):"),
           r"\begin{align*}",
           (r"  \dot P_1 &= \frac{\beta_e(P_1)}{V_1}\left(q_a - A_1 \dot d - C_t (P_1 - P_2)"
           r"\right), \quad \dot P_2 = \frac{\beta_e(P_2)}{V_2}\left(q_b + A_2 \dot d + "
           r"C_t (P_1 - P_2)\right) \\"),
           r"  f &= A_1 P_1 - A_2 P_2 - F_f(\dot d) + F_{stop}(d, \dot d)",
           r"\end{align*}"]
    sup = mech.supply
    kind = "constant" if sup.source is None else sup.source.kind
    text = {"constant": "a constant supply pressure $P_s$",
            "pump_relief": "a fixed-displacement pump with a relief valve; the supply "
                           "pressure is a state, $\\dot p_s = \\beta_e(p_s)/V_s\\,(Q_p - "
                           "Q_r(p_s) - \\sum_i Q_{P,i})$",
            "load_sensing": "a load-sensing pump holding $p_s = p_{LS} + \\Delta p_{LS}$ up "
                            "to its flow limit, its unloading valve bleeding the line down to "
                            "that target; every compensated section metering with "
                            "$p_s - p_{LS}$, bounded by its own $p_s - P_{port}$ and never "
                            "negative"}[kind]
    out.append(f"Supply: {text}. Orifices: $r$ is the signed root with a laminar core "
               "below $10^5$ Pa.")
    if kind == "load_sensing":
        out += _load_sensing(hydraulic_parameters(mech))
    rows, v = [], hydraulic_parameters(mech)
    for f in formulas(model):
        rows.append(f"  \\text{{{tex_escape(f.key)}}}: &\\quad {f.latex}")
    for name, act in mech.actuators.items():
        h = act.hydraulics
        valve = "pressure-compensated (paper eq.~27--29)" if h.valve is None else {
            "pressure_compensated": "pressure-compensated (paper eq.~27--29)",
            "4/3": "4/3 proportional, four metering edges",
            "servo": "servo valve, rated flow at rated pressure drop"}[h.valve.kind]
        spool = h.spool_order
        # every drive's sentence ends with its valve and orifice law
        tail = (f"; valve {valve}" + (f", spool of order {spool}" if spool else "") + "; "
                + _orifice_law(h, v, name) + ".")
        if h.cylinder == "motor":
            out.append(_swing_motor(name, h) + tail)
            continue
        if h.cylinder == "twin":
            out.append(_twin(name, h) + tail)
            continue
        out.append(f"Cylinder \\texttt{{{tex_escape(name)}}}: "
                   f"{h.cylinder.replace('_', '-')}, $A_1 = {num(h.area_cap)}$, "
                   f"$A_2 = {num(h.area_rod)}$" + tail)
    if rows:
        out += [r"\begin{align*}", " \\\\\n".join(rows), r"\end{align*}"]
    return out


def _twin(name: str, h) -> str:
    """The sentence of a two-cylinder swing drive (hydraulics/twin_cylinders.py), up to
    its valve."""
    pair = h.cranks
    return (f"Swing drive \\texttt{{{tex_escape(name)}}}: two cylinders ($A_1 = "
            f"{num(h.area_cap)}$, $A_2 = {num(h.area_rod)}$, $s_{{\\min}} = {num(pair.s_min)}$, "
            f"stroke ${num(pair.stroke)}$ m) on a crank of the slew post, cross-connected: "
            "port 1 joins the cap of the first and the rod of the second, port 2 the others; "
            "read as the equations above with $d = \\psi$ (rad), the areas the port levers "
            "$a_1 = A_1 J_1 - A_2 J_2$, $a_2 = A_2 J_1 - A_1 J_2$ (m$^3$/rad, $J_k = "
            "\\partial d_k/\\partial\\psi$ of each cylinder's length $d_k(\\psi)$) and "
            "$V_1$, $V_2$ the joined chamber volumes; its torque is $J_1 F_1 + J_2 F_2 = a_1 P_1 "
            "- a_2 P_2$")


def _swing_motor(name: str, h) -> str:
    """The sentence of a swing drive (hydraulics/swing_motor.py), up to its valve: the motor
    read as a cylinder of equal areas a = i D/(2π) whose d is the slew angle, constant line
    volumes."""
    e = h.extra
    text = (f"Swing drive \\texttt{{{tex_escape(name)}}}: hydraulic motor of displacement "
            f"$D = {num(e['displacement'])}$ m$^3$/rev through a gear $i = "
            f"{num(e['gear_ratio'])}$, read as the equations above with $d = \\psi$ (rad), "
            f"$A_1 = A_2 = a = i D/(2\\pi) = {num(h.area_cap)}$ m$^3$/rad and constant line "
            f"volumes $V_1 = V_{{01}}$, $V_2 = V_{{02}}$; its torque about the slew axis is "
            f"$f = \\eta\\, a (P_1 - P_2) - F_f(\\dot\\psi)$, $\\eta = "
            f"{num(e['efficiency'])}$")
    if "relief_setting" in e:
        text += (f"; crossport reliefs at ${num(e['relief_setting'])}$ Pa pass oil from the "
                 "high port to the low one above their setting")
    if "brake_torque" in e:
        text += (f"; a holding brake of ${num(e['brake_torque'])}$ N m opposes the motion "
                 "while the valve is centred")
    return text

