"""Plain-text descriptions of models and results, for the command line and reports."""

from __future__ import annotations

import numpy as np

from redyn.mechanics.mechanism import display, display_units
from redyn.mechanics.model import Model
from redyn.mechanics.stage import Stage, is_dyad
from redyn.plant.strokes import reach


def _fmt(a, digits: int = 8) -> str:
    return np.array2string(np.asarray(a), precision=digits, suppress_small=False,
                           max_line_width=100)


def _path(mech, body: str) -> list[str]:
    """Bodies from the frame to ``body`` along the chain that carries it."""
    dyads = {b.name: dy for dy in mech.dyads for b in dy.bodies}
    if body == "ground":
        return ["ground"]
    if body in mech.links:
        parent = mech.links[body].parent
        # a sliding link's prismatic joint: "=" as between a cylinder's barrel and rod
        return _path(mech, parent or "ground") + [
            f"= {body}" if mech.links[body].slide is not None else body]
    dy = dyads[body]
    if isinstance(dy, Stage):         # its host's chain, then its own joint
        return _path(mech, dy.host) + [f"= {body}" if dy.joint == "P" else body]
    # the chain (k): RRR from the first body's host, RRP from the slider's guide
    k = 1 if dy.guide is not None else 0
    first = _path(mech, dy.outer[k][0]) + [dy.bodies[k].name]
    return first if body == dy.bodies[k].name else first + [body]


def _chain(mech, body: str) -> str:
    """``_path`` as text: "ground - main - outer = extension" (= a prismatic joint)."""
    return " - ".join(_path(mech, body)).replace(" - = ", " = ")


def describe_decomposition(model: Model) -> list[str]:
    """The modules in closing order: chain, coordinates q_i, closure point (text lines)."""
    mech, out = model.mechanism, ["decomposition (closing order):"]
    cn = ", ".join(model.coordinate_names)
    for k, mod in enumerate(mech.modules, start=1):
        if mod.kind == "links":
            chains = sorted({_chain(mech, name) for name in mod.links}, key=len)
            out.append(f"  {k}. {mod.name}: links {', '.join(mod.links)}, explicit "
                       f"in q = [{cn}] (J_i = I, H_i = 0)")
            out += [f"       chain {c}" for c in chains if not any(
                o != c and o.startswith(c) for o in chains)]
            for name in mod.links:
                link = mech.links[name]
                if link.slide is not None:
                    c = model.coordinate_names[int(np.flatnonzero(link.slide.coeffs)[0])]
                    out.append(f"       {name} slides on {link.parent or 'ground'} (prismatic "
                               f"joint, coordinate {c} in m)")
        elif mod.kind == "dyad":
            dy = next(d for d in mech.dyads if d.name == mod.name)
            b1, b2 = (b.name for b in dy.bodies)
            if dy.guide is None:
                (h2, p2, _) = dy.outer[1]
                out.append(f"  {k}. {mod.name}: RRR dyad {b1} + {b2}, q_i = [q_pre, "
                           f"phi_{b1}, phi_{b2}]")
                out.append(f"       chain {_chain(mech, b2)}, closes at {h2}.{p2}")
            else:
                (h1, p1, _), (g, _, _) = dy.outer
                out.append(f"  {k}. {mod.name}: RRP dyad {b1} (rod) + {b2} (slider on "
                           f"{g} {'-'.join(dy.guide)}), q_i = [q_pre, s_{b2}, phi_{b1}]")
                out.append(f"       chain {_chain(mech, b1)}, closes at {h1}.{p1}")
        elif mod.kind == "stage":
            st = next(d for d in mech.dyads if d.name == mod.name)
            body = st.bodies[0].name
            if st.joint == "W":
                out.append(f"  {k}. {mod.name}: {body} welded at {st.host}.{st.host_point} (a "
                           f"body a dyad places, or a stage), q_i = [q_{st.host}]")
                out.append(f"       chain {_chain(mech, body)}")
                continue
            c = model.coordinate_names[st.coordinate]
            joint = (f"slides on {st.host} {'-'.join(st.line)} (prismatic joint, coordinate "
                     f"{c} in m)" if st.joint == "P" else
                     f"turns on {st.host}.{st.host_point} (revolute joint, coordinate {c})")
            out.append(f"  {k}. {mod.name}: stage {body} on {st.host} (placed by a dyad), q_i = "
                       f"[q_{st.host}, {c}]")
            out.append(f"       chain {_chain(mech, body)}; {body} {joint}")
        else:
            act = mech.actuators[mod.actuator]
            base = act.barrel_link or "ground"
            pre = "q_pre, " if act.barrel_link else ""
            out.append(f"  {k}. {mod.name}: RPR cylinder {mod.actuator}, q_i = [{pre}theta, d]")
            out.append(f"       chain {_chain(mech, base)} - barrel = rod, closes "
                       f"at {'.'.join(act.rod_eye)}")
    return out


def _reach_line(k: int, a, span) -> str | None:
    """The cylinder's lengths over the coordinates' working range (``plant/strokes.reach``,
    sampled), and by how much they leave its stroke, if they do; None without a reach."""
    if span is None:
        return None
    lo, hi = float(span[0][k]), float(span[1][k])
    end = a.s_min + a.stroke
    text = f"  {'':12s} over the coordinates' range d runs {lo:.4g}..{hi:.4g}"
    beyond = [f"{(a.s_min - lo) * 1e3:.1f} mm below s_min" if lo < a.s_min - 1e-6 else "",
              f"{(hi - end) * 1e3:.1f} mm beyond s_min + stroke" if hi > end + 1e-6 else ""]
    beyond = [b for b in beyond if b]
    if beyond:
        text += (f": {' and '.join(beyond)} (the end stops hold it there; narrow the "
                 "coordinates' range or lengthen the stroke to work there)")
    return text


def describe_model(model: Model, q=None, qdot=None) -> str:
    """The machine (points, links, modules, actuators) and its terms at (q, q̇) (rad, rad/s)."""
    mech = model.mechanism
    q = mech.q_reference if q is None else np.asarray(q, float)
    qdot = np.zeros(model.n) if qdot is None else np.asarray(qdot, float)
    out = [f"{mech.title or mech.name}  [{mech.name}]", f"  file: {mech.source}", ""]
    out.append(f"coordinates ({display_units(mech.coordinates)}):")
    for c in mech.coordinates:
        out.append(f"  {c.name:10s} reference {c.display(c.reference):9.4f}  range "
                   f"[{c.display(c.lower):.1f}, {c.display(c.upper):.1f}]"
                   f"{' m' if c.unit == 'm' else ''}  {c.description}")
    sl = mech.slew
    if sl is not None:
        out.append(f"slewing base: the carriage '{sl.carriage}' turns by "
                   f"{mech.coordinates[sl.coordinate].name} about axis {_fmt(sl.axis, 6)} "
                   f"through {_fmt(sl.point, 6)} m (base frame), driven by {sl.drive}; mass "
                   f"{sl.body.mass:.1f} kg, com {_fmt(sl.body.com, 6)} m")
        out.append(f"front plane: origin {_fmt(sl.origin, 6)} m, axes Y {_fmt(sl.frame[:, 1], 6)}"
                   f", Z {_fmt(sl.frame[:, 2], 6)}, normal {_fmt(sl.frame[:, 0], 6)} (carriage "
                   "frame)")
    out.append("fixed points (m):" if sl is None else
               "fixed points (m, in the front plane: the carriage's pins):")
    for k, v in mech.points.items():
        out.append(f"  {k:10s} {_fmt(v, 6)}")
    out.append("links (mass kg, inertia kg m^2):")
    for name, link in mech.links.items():
        carrier = link.parent or (sl.carriage if sl is not None else "ground")
        out.append(f"  {name:18s} on {carrier:14s} mass {link.body.mass:8.1f}  "
                   f"inertia {link.body.inertia:7.2f}  points {', '.join(link.points) or '-'}")
    for dy in mech.dyads:
        for b in dy.bodies:
            out.append(f"  {b.name:18s} {'stage' if isinstance(dy, Stage) else 'dyad '} "
                       f"{dy.name:11s} mass {b.body.mass:8.1f}  "
                       f"inertia {b.body.inertia:7.2f}  points {', '.join(b.points) or '-'}")
    pl = mech.payload
    if pl is not None:
        where = f"point {pl.point} " if pl.point else ""
        out.append(f"payload: {pl.mass:g} kg on {pl.body} at {where}{_fmt(pl.com, 6)} m "
                   "(its frame; the run-time parameter payload.mass)")
    out.append("actuators (m):")
    span = reach(model)
    for k, (name, a) in enumerate(mech.actuators.items()):
        if name not in mech.cylinders:
            out.append(f"  {name:12s} swing drive: d = {mech.coordinates[a.coordinate].name} "
                       "(rad), force = torque about the slew axis (N m)")
            out += _twin_lines(a, mech.coordinates[a.coordinate])
            continue
        where = (_fmt(a.barrel_pivot, 6) if a.barrel_link is None else
                 f"{_fmt(a.barrel_pivot, 6)} on {a.barrel_link}")
        out.append(f"  {name:12s} barrel at {where}"
                   f"  rod eye {'.'.join(a.rod_eye)}  d in [{a.s_min:.4g}, {a.s_min + a.stroke:.4g}]")
        line = _reach_line(k, a, span)
        if line:
            out.append(line)
        cb = a.hydraulics.counterbalance if a.hydraulics else None
        if cb is not None:
            out.append(f"  {'':12s} counterbalance valve on the {cb.side} side: setting "
                       f"{cb.setting / 1e6:.4g} MPa, pilot ratio {cb.pilot_ratio:g}, area "
                       f"{cb.area:.4g} m^2, open over {cb.opening_band / 1e6:.4g} MPa")
    out.append("modules:")
    for mod in mech.modules:
        on_link = mod.kind == "cylinder" and mech.actuators[mod.actuator].barrel_link
        rrp = mod.kind == "dyad" and any(is_dyad(d) and d.guide for d in mech.dyads
                                         if d.name == mod.name)
        what = (", ".join(mod.links) if mod.kind == "links" else
                f"stage {mod.links[0]} on a dyad body, q_i = [q_host, its coordinate]"
                if mod.kind == "stage" else
                f"RRP dyad {' + '.join(mod.links)}, q_i = [q_pre, s, phi]" if rrp else
                f"RRR dyad {' + '.join(mod.links)}, q_i = [q_pre, phi_1, phi_2]"
                if mod.kind == "dyad" else
                f"cylinder {mod.actuator}, q_i = [{'q, theta_rel' if on_link else 'theta'}, d]")
        out.append(f"  {mod.name:6s} {mod.kind:9s} {what}")
    if mech.loops:
        out.append("loops closed by parallelograms and redundant links: " + ", ".join(
            f"{a} = {b}" for _, a, b in mech.loops))
    if mech.graph is not None:
        out += describe_decomposition(model)
        mu = model.transmission_angles(q)
        if mu:
            out.append("transmission angles (deg; 0 = toggle): " + ", ".join(
                f"{k} {v:.2f}" for k, v in mu.items()))
    out.append("")
    units = display_units(mech.coordinates)
    rates = "rad/s" if units == "deg" else "rad/s, m/s"
    out.append(f"at q = {_fmt(display(mech.coordinates, q), 6)} {units}, qdot = "
               f"{_fmt(qdot, 6)} {rates}:")
    d, J, H = model.kinematics(q)
    M, Cqd, G = model.joint_space(q, qdot)
    out += _outside(mech, q, d)
    for label, val in (("d (m)", d), ("J = dd/dq (m/rad)", J), ("H (m/rad^2), per cylinder", H),
                       ("M (kg m^2)", M), ("C qdot (N m)", Cqd), ("G (N m)", G)):
        out.append(f"{label}:\n{_fmt(val)}")
    if model.fully_actuated:
        ddot = J @ qdot
        D_d, Cd, G_d = model.actuator_space(d, ddot)
        for label, val in (("ddot (m/s)", ddot), ("D_d (kg)", D_d), ("C_d ddot (N)", Cd),
                           ("G_d (N)", G_d)):
            out.append(f"{label}:\n{_fmt(val)}")
    else:
        out.append(f"actuator space: not available ({model.symbolic.inverse_reason})")
    return "\n".join(out)


def _outside(mech, q, d) -> list[str]:
    """Notes for a state beyond the file's ranges: a coordinate outside its range (where
    the loops were checked), a cylinder outside its stroke, a swing outside its range."""
    out = []
    for c, x in zip(mech.coordinates, q):
        if not c.lower - 1e-12 <= x <= c.upper + 1e-12:
            u = c.display_unit
            out.append(f"note: {c.name} = {c.display(x):.6g} {u} lies outside its range "
                       f"[{c.display(c.lower):.6g}, {c.display(c.upper):.6g}] {u}")
    for (name, act), x in zip(mech.actuators.items(), d):
        lo, hi = act.s_min, act.s_min + act.stroke
        if not lo - 1e-12 <= x <= hi + 1e-12:
            what, u = ("stroke", "m") if name in mech.cylinders else ("slew range", "rad")
            out.append(f"note: {name} at d = {x:.6g} {u} lies outside its {what} "
                       f"[{lo:.6g}, {hi:.6g}] {u}")
    return out


def describe_model_list() -> str:
    """The built-in and gallery machines: name, title, features and the file of each."""
    import tomllib

    from redyn.io.load import builtin_models, gallery_models, model_path

    out = []
    for heading, names in (("built-in machines:", builtin_models()),
                           ("gallery (example machines; copy one to start your own, "
                            "docs/own-machine.md):", gallery_models())):
        out.append(heading)
        for name in names:
            path = model_path(name)
            with open(path, "rb") as fh:
                title = tomllib.load(fh).get("model", {}).get("title", "")
            out += [f"  {name:22s} {title}", f"  {'':22s} {path}"]
    return "\n".join(out)


def _twin_lines(a, c) -> list[str]:
    """A two-cylinder slew's cylinders: base, pin, lengths over the slew range and any dead
    centre (J_k = 0) inside it, where the other cylinder alone turns the slew."""
    h = a.hydraulics
    if h is None or h.cylinder != "twin":
        return []
    pair, out = h.cranks, []
    for k, crank in enumerate(pair.cranks, 1):
        lo, hi = crank.extremes(a.lower, a.upper)
        dead = ", ".join(f"{c.display(x):.4g}" for x in crank.toggles(a.lower, a.upper))
        out.append(f"  {'':12s} cylinder {k}: base {_fmt(crank.base, 6)} (base frame), pin "
                   f"{_fmt(crank.pin, 6)} (carriage), {lo:.4g}..{hi:.4g} m of [{pair.s_min:.4g}, "
                   f"{pair.s_min + pair.stroke:.4g}]"
                   + (f"; dead centre at {dead} {c.display_unit} (the other cylinder drives)"
                      if dead else ""))
    return out
