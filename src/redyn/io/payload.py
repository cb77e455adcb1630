"""``[payload]`` of a model file: a point mass carried by a link (mechanics/inertial.py).

    [payload]
    body = "bucket"          # a link of [links] (explicit or placed by a dyad)
    point = "tip"            # one of its points, or com = [x, y] (m, its frame)
    mass = 0.0               # kg, default 0: the run-time parameter "payload.mass"

On a slewing machine ``com = [x, y, z]`` as a link's: z the lateral offset (m) along the
front plane's normal ("payload.com_z"; a point of the body is in the plane, z = 0).
"""

from __future__ import annotations

from redyn.io.reader import Reader, Table, local_point
from redyn.mechanics.mechanism import Payload


def read_payload(r: Reader, top: Table, links, slewing: bool = False) -> Payload | None:
    """The payload of the file, or None without ``[payload]``; links: the file's links
    by name (``GraphLink``: points in the file's frames); slewing: a slewing machine's
    (a com may be [x, y, z])."""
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
        com, lateral = links[body].points[point], 0.0
    else:
        v = t.raw("com")
        if isinstance(v, list) and len(v) == 3 and not slewing:
            raise r.error(f"expected com = [x, y] in the body's plane, found {v!r}: a "
                          "lateral offset [x, y, z] belongs to a slewing machine's payload",
                          t.key("com"))
        if isinstance(v, list) and len(v) not in (2, 3):
            raise r.error(f"expected com = [x, y] (m, in the body's frame) or [x, y, z] with z "
                          f"the lateral offset along the plane normal, found {v!r}",
                          t.key("com"))
        if isinstance(v, list) and len(v) == 3:
            c = r.vector(v, "length", t.key("com"), 3)
            com, lateral = c[:2], float(c[2])
        else:
            com, lateral = local_point(r, v, t.key("com")), 0.0
    mass = t.number("mass", "mass", default=0.0, nonneg=True)
    t.done()
    return Payload(body, mass, com, point, lateral)
