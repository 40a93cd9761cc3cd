"""
The articulated vehicle's outline for a costmap: one polygon around the tractor and the trailer.

Nav2's costmaps take the robot's footprint as one polygon in the robot's frame
(``geometry_msgs/Polygon`` on ``<costmap>/footprint``, checked against obstacles at the robot's
pose). A tractor-trailer has two bodies whose relative pose changes with the hitch angle, so the
polygon is rebuilt from the measured state: the convex hull of both bodies' corners. The hull
covers both bodies (and the wedge between them at a large hitch angle: conservative, never
less than the bodies). Pure numpy.
"""

import math
from typing import Sequence, Tuple

import numpy as np

#: A body as (behind, ahead, width) in m: from ``behind`` its reference point to ``ahead`` of it.
Body = Tuple[float, float, float]


def body_corners(x: float, y: float, heading: float, body: Body) -> np.ndarray:
    """Return the 4 corners (4, 2) in m of a body whose reference point is (x, y), heading rad."""
    back, front, width = (float(v) for v in body)
    c, s = math.cos(heading), math.sin(heading)
    h = 0.5 * width
    local = np.array([(-back, -h), (front, -h), (front, h), (-back, h)])
    return np.column_stack((x + c * local[:, 0] - s * local[:, 1],
                            y + s * local[:, 0] + c * local[:, 1]))


def bodies(q: Sequence[float], d: float, tractor: Body,
           trailer: Body) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the corners of the tractor (about its axle centre P) and the trailer (about K).

    q = [x, y, phi, theta] (m, m, rad, rad): K and the two headings; d the hitch length (m).
    """
    x, y, phi, theta = (float(v) for v in q)
    px, py = x + d * math.cos(theta), y + d * math.sin(theta)
    return body_corners(px, py, phi, tractor), body_corners(x, y, theta, trailer)


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Return the convex hull of (n, 2) points, counter-clockwise, no repeated first point."""
    pts = sorted(set(map(tuple, np.round(np.asarray(points, dtype=float), 12))))
    if len(pts) <= 2:
        return np.array(pts)

    def half(seq: list) -> list:
        out: list = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0.0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def footprint(q: Sequence[float], d: float, tractor: Body, trailer: Body,
              in_tractor_frame: bool = True) -> np.ndarray:
    """
    Return the vehicle's outline (n, 2) in m: the hull of both bodies at state q.

    In the tractor's frame (origin P, x along phi: Nav2's ``footprint``), or with
    ``in_tractor_frame`` false in q's fixed frame.
    """
    a, b = bodies(q, d, tractor, trailer)
    hull = convex_hull(np.vstack((a, b)))
    if not in_tractor_frame:
        return hull
    x, y, phi, theta = (float(v) for v in q)
    px, py = x + d * math.cos(theta), y + d * math.sin(theta)
    c, s = math.cos(phi), math.sin(phi)
    rel = hull - (px, py)
    return np.column_stack((c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]))
