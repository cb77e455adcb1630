"""``[payload]`` of a model file: a point mass carried by a link (mechanics/inertial.py).

    [payload]
    body = "bucket"          # a link of [links] (explicit or placed by a dyad)
    point = "tip"            # one of its points, or com = [x, y] (m, its frame)
    mass = 0.0               # kg, default 0: the run-time parameter "payload.mass"
"""

from __future__ import annotations

from redyn.io.reader import Reader, Table, local_point
from redyn.mechanics.mechanism import Payload


def read_payload(r: Reader, top: Table, links) -> Payload | None:
    """The payload of the file, or None without ``[payload]``; links: the file's links
    by name (``GraphLink``: points in the file's frames)."""
    if not top.has("payload"):
        return None
    t = top.table("payload")
    body = t.string("body")
    if body not in links:
        raise r.error(f"no link '{body}' (the links are {', '.join(links)})", t.key("body"))
    if t.has("point") == t.has("com"):
        raise r.error("give the payload's place as point = \"NAME\" (a point of the body) "
                      "or com = [x, y] (m, in the body's frame), one of the two",
                      t.key("point"))
    point = None
    if t.has("point"):
        point = t.string("point")
        if point not in links[body].points:
            raise r.error(f"link '{body}' has no point '{point}' (its points are "
                          f"{', '.join(links[body].points)})", t.key("point"))
        com = links[body].points[point]
    else:
        com = local_point(r, t.raw("com"), t.key("com"))
    mass = t.number("mass", "mass", default=0.0, nonneg=True)
    t.done()
    return Payload(body, mass, com, point)
