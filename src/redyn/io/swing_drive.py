"""[actuators.NAME] with kind = "swing": the swing drive of a slewing base, and its
hydraulic motor, gear, port reliefs, brake and valve when the file has [hydraulics]
(hydraulics/swing_motor.py, docs/model-format.md); kind = "rack": a cylinder through rack
and pinion instead of the motor (hydraulics/rack.py); kind = "cylinders": two cylinders
pushing a crank on the slew post, cross-connected to one valve (hydraulics/twin_cylinders.py,
mechanics/crank.py)."""

from __future__ import annotations

from redyn.hydraulics.swing_motor import SwingBrake
from redyn.io import circuit
from redyn.io.reader import Reader, Table
from redyn.mechanics.crank import Crank, CrankPair
from redyn.mechanics.mechanism import Hydraulics, admissible

#: The fields of every swing drive beyond its motor's or rack's: (dimension, required).
DRIVE_FIELDS = {"relief_setting": ("pressure", False), "brake_torque": ("torque", False),
                "brake_release": ("ratio", False),
                "brake_engage_speed": ("angular_velocity", False)}
#: The motor's fields: (dimension, required) — the names of its hydraulic parameters.
MOTOR_FIELDS = {"displacement": ("volume", True), "gear_ratio": ("ratio", True),
                "efficiency": ("ratio", False), **DRIVE_FIELDS}
#: The brake's fields beyond its torque, and their defaults, SwingBrake's
#: (hydraulics/swing_motor.py): the release threshold x_r (fraction of the spool's
#: travel), the engage speed ω_e [rad/s].
BRAKE_DEFAULTS = {"brake_release": SwingBrake.release,
                  "brake_engage_speed": SwingBrake.engage_speed}
VALVE_FIELDS = ("valve_gain", "deadband", "gmax_cap", "gmax_rod")
#: A cylinder-and-rack slew's fields (kind = "rack", hydraulics/rack.py): the pinion's
#: radius r, the cylinder's stroke and its piston's travel from the retracted end at ψ = 0.
RACK_FIELDS = {"pinion_radius": ("length", True), "rack_stroke": ("length", True),
               "rack_offset": ("length", True), **DRIVE_FIELDS}
#: A two-cylinder slew's (kind = "cylinders"): the drive's fields; its geometry (each
#: cylinder's base and pin, the pair's s_min and stroke) is read by ``crank_pair``.
TWIN_FIELDS = dict(DRIVE_FIELDS)
KINDS = {"swing": MOTOR_FIELDS, "rack": RACK_FIELDS, "cylinders": TWIN_FIELDS}


def swing(r: Reader, t: Table, sup, sl) -> Hydraulics | None:
    """The swing drive's hydraulics (a Hydraulics with cylinder = "motor": ports A and B
    as the cap and rod chambers, the motor's fields in ``extra``; kind = "rack": cylinder
    = "rack", its areas, the rack's fields in ``extra``; kind = "cylinders": cylinder =
    "twin", ports A and B the joined volumes, the pair's geometry in ``cranks``), or None
    without [hydraulics] (the drive is then a torque input). ``sl``: the Slew."""
    kind = t.string("kind")
    if kind not in KINDS:
        raise r.error(f"expected \"swing\" (the drive of a slewing base: a motor), "
                      f"\"rack\" (a cylinder through rack and pinion) or \"cylinders\" "
                      f"(two cylinders on a crank; a cylinder between two pins has no "
                      f"kind), found {kind!r}", t.key("kind"))
    if sup is None:
        return None
    extra = {}
    for k, (dim, required) in KINDS[kind].items():
        if not required and not t.has(k):
            continue
        extra[k] = t.number(k, dim)
        ok, need = admissible(k)
        if not ok(extra[k]):
            raise r.error(f"must be {need}, found {t.data[k]!r}", t.key(k))
    if kind == "swing":
        extra.setdefault("efficiency", 1.0)
    _brake(r, t, extra)
    valve = circuit.valve(r, t, sup)
    v = {}
    fields = {"dead_volume_cap": "volume", "dead_volume_rod": "volume", "leakage": "leakage",
              "coulomb_friction": "torque", "viscous_friction": "rotary_damping"}
    if valve is None:
        fields.update({"valve_gain": "gain", "deadband": "ratio", "gmax_cap": "area",
                       "gmax_rod": "area"})
        if sup.compensator_dp is None:
            raise r.error("missing required field (the paper's valve written on the swing "
                          "drive needs it)", "hydraulics.compensator_dp")
    for k, dim in fields.items():
        v[k] = t.number(k, dim)
        ok, need = admissible(k)
        if not ok(v[k]) or (k.startswith("dead_volume") and not v[k] > 0):
            need = "> 0 (the volume of the lines between valve and motor)" if \
                k.startswith("dead_volume") else need
            raise r.error(f"must be {need}, found {t.data[k]!r}", t.key(k))
    cranks = crank_pair(r, t, sl) if kind == "cylinders" else None
    if kind == "swing":
        a1 = a2 = extra["gear_ratio"] * extra["displacement"] / (2 * 3.141592653589793)
    else:
        a1, a2 = t.number("area_cap", "area", positive=True), t.number("area_rod", "area",
                                                                       positive=True)
        if a2 > a1:
            raise r.error(f"must be at most area_cap = {a1:g} m^2", t.key("area_rod"))
        if kind == "rack" and not extra["rack_offset"] <= extra["rack_stroke"]:
            raise r.error(f"must lie within the stroke, rack_stroke = "
                          f"{extra['rack_stroke']:g} m", t.key("rack_offset"))
    hyd = Hydraulics(a1, a2, v["dead_volume_cap"], v["dead_volume_rod"], v["leakage"],
                     v["coulomb_friction"], v["viscous_friction"], v.get("valve_gain"),
                     v.get("deadband"), v.get("gmax_cap"), v.get("gmax_rod"), valve=valve,
                     cylinder={"swing": "motor", "rack": "rack", "cylinders": "twin"}[kind],
                     extra=extra, cranks=cranks)
    t.done()
    return hyd


def crank_pair(r: Reader, t: Table, sl) -> CrankPair:
    """The two cylinders of kind = "cylinders": ``cylinder_1``, ``cylinder_2`` = { base =
    [x, y, z] (base frame), pin = [x, y, z] (carriage frame) or the name of a point of the
    carriage } in m, cylinder 1's cap and
    cylinder 2's rod on port A; ``s_min``, ``stroke`` (m) of both, as a cylinder's."""
    s_min = t.number("s_min", "length", positive=True)
    stroke = t.number("stroke", "length", positive=True)
    cranks = []
    for k in ("cylinder_1", "cylinder_2"):
        c = t.table(k)
        base = c.vector("base", "length", 3)
        if isinstance(c.raw("pin"), str):        # a named point of the carriage
            name = c.string("pin")
            if name not in sl.points:
                raise r.error(f"no point {name!r} on the carriage '{sl.carriage}' (it has "
                              f"{', '.join(sl.points) or 'none'})", c.key("pin"))
            pin = sl.points[name]
        else:
            pin = c.vector("pin", "length", 3)
        c.done()
        cranks.append(Crank(base, pin, sl.axis, sl.point))
    return CrankPair(tuple(cranks), s_min, stroke)


def _brake(r: Reader, t: Table, extra: dict) -> None:
    """The brake's fields (with their defaults) and its state "brake_locked" (0: released
    or slipping, 1: engaged; ``plant/brake.py`` switches it) when the drive has a brake."""
    if "brake_torque" not in extra:
        for k in BRAKE_DEFAULTS:
            if k in extra:
                raise r.error("needs brake_torque (the brake's rated holding torque)",
                              t.key(k))
        return
    for k, v in BRAKE_DEFAULTS.items():
        extra.setdefault(k, v)
    extra["brake_locked"] = 0.0
