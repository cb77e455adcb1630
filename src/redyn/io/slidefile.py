"""Slider coordinates in the model file: ``[coordinates.NAME] slider = [guide, stage]`` (the
displacement of a prismatic joint of ``[topology] prismatic``, in m), the check that a
stage of given ``length`` stays in its guide over its stroke, and a cylinder that drives a
slider directly (``[actuators.NAME] along = "coordinate"``: its axis along the slide, so
d = ±s + constant). docs/model-format.md, "Sliders as coordinates".
"""

from __future__ import annotations

import numpy as np

from redyn.io.reader import Reader, Table
from redyn.mechanics.graph import SLIDE, Driver, JointGraph, Slider
from redyn.mechanics.mechanism import LENGTH, Coordinate

#: Relative tolerance (of the points' size) of "the cylinder's axis is along the slide".
ALONG_TOLERANCE = 1e-9


def slide_driver(r: Reader, c: Table, k: int, sliders: tuple[Slider, ...]) -> Driver:
    """The Driver of coordinate k (index) given by ``slider = [guide, stage]``."""
    pair = c.raw("slider")
    if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(x, str) for x in pair)):
        raise r.error(f"expected the guide and the sliding body, [guide, stage], found "
                      f"{pair!r}", c.key("slider"))
    for other in ("pin", "angle"):
        if c.has(other):
            raise r.error("a slider coordinate is the displacement of its prismatic joint: "
                          f"it has no '{other}' (a pin angle has no 'slider')", c.key(other))
    at = [i for i, s in enumerate(sliders) if (s.guide, s.body) == tuple(pair)]
    if not at:
        back = [s for s in sliders if (s.body, s.guide) == tuple(pair)]
        hint = (f" (the slider of [topology] prismatic runs '{pair[1]}' on '{pair[0]}': "
                f"write [\"{pair[1]}\", \"{pair[0]}\"])" if back else "")
        raise r.error(f"no slider of [topology] prismatic runs '{pair[1]}' on the guide "
                      f"'{pair[0]}'{hint}", c.key("slider"))
    return Driver(k, at[0], SLIDE, (pair[0], pair[1]), c.key("slider"))


def check_stroke(r: Reader, sl: Slider, coord: Coordinate, graph_local) -> None:
    """A stage of known length must stay in its guide (the segment between the guide's two
    points) over its whole stroke: its rear end, ``length`` behind its point, neither
    beyond the guide's second point (it would fall out) nor behind its first."""
    if sl.length is None:
        return
    g1, g2 = (graph_local(sl.guide, p) for p in sl.line)
    guide = float(np.linalg.norm(g2 - g1))
    field = f"coordinates.{coord.name}.range"
    rear_out = coord.upper - sl.length          # rear end ahead of the mouth G2 (> 0: out)
    if not rear_out < 0:
        raise r.error(f"the stage '{sl.body}' leaves its guide '{sl.guide}': at "
                      f"{coord.name} = {coord.upper:.6g} m its rear end, {sl.length:.6g} m "
                      f"behind its point, is {rear_out:.6g} m beyond the guide's end "
                      f"{sl.line[1]} (it must overlap the guide; stroke at most "
                      f"< {sl.length:.6g} m)", field)
    rear_back = -(coord.lower - sl.length) - guide   # behind the guide's first point
    if rear_back > 0:
        raise r.error(f"the stage '{sl.body}' leaves its guide '{sl.guide}': at "
                      f"{coord.name} = {coord.lower:.6g} m its rear end is {rear_back:.6g} m "
                      f"behind the guide's other end {sl.line[0]} (the guide is "
                      f"{guide:.6g} m long)", field)


def along(r: Reader, graph: JointGraph, cyl, name: str, field: str, coords) -> None:
    """Check a cylinder declared to drive slider coordinate ``name`` directly: one pin on
    the guide, the other on the stage, and its axis along the slide at every stroke (the
    eye's offset from the line equal to the base's), so that d = ±s + constant."""
    coord = next((c for c in coords if c.name == name), None)
    drv = next((d for d in graph.drivers if coord is not None
                and d.coordinate == coords.index(coord)), None)
    if coord is None or coord.kind != LENGTH or drv is None:
        sliders = [c.name for c in coords if c.kind == LENGTH]
        raise r.error(f"'{name}' is not a slider coordinate (slider coordinates: "
                      f"{', '.join(sliders) or 'none'})", field)
    sl = graph.sliders[drv.pin]
    ends = {cyl.base[0]: cyl.base, cyl.eye[0]: cyl.eye}
    if set(ends) != {sl.guide, sl.body}:
        raise r.error(f"a cylinder that drives the slider '{name}' directly has one pin on "
                      f"the guide '{sl.guide}' and the other on the stage '{sl.body}'; its "
                      f"pins are on '{cyl.base[0]}' and '{cyl.eye[0]}'", field)
    g1, g2 = (graph.local(sl.guide, p) for p in sl.line)
    u = (g2 - g1) / float(np.linalg.norm(g2 - g1))
    normal = np.array([-u[1], u[0]])
    on_guide = graph.local(*ends[sl.guide])
    on_stage = graph.local(*ends[sl.body]) - graph.local(sl.body, sl.point)  # stage frame
    offset = float((g2 - on_guide) @ normal + on_stage[1])   # normal part of base → eye
    scale = 1.0 + float(np.abs(np.concatenate([g1, g2, on_guide, on_stage])).max())
    if abs(offset) > ALONG_TOLERANCE * scale:
        raise r.error(f"the cylinder's axis is not along the slider '{name}' it drives "
                      f"directly: its pins are {abs(offset) * 1e3:.6g} mm apart across the "
                      f"slide ({cyl.base[0]}.{cyl.base[1]} and {cyl.eye[0]}.{cyl.eye[1]} "
                      "must be equally far from the slider's line); pin it so, or drop "
                      "'along' to drive the slider through a linkage", field)
