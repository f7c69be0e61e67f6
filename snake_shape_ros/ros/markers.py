"""RViz markers of the snake's shape: body, wheels (grounded or lifted), support polygon, COG.

Pure message building from arrays the core computes; no geometry here.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

NAMESPACE = 'shape_control'
GROUNDED = ColorRGBA(r=0.1, g=0.7, b=0.2, a=1.0)
LIFTED = ColorRGBA(r=0.9, g=0.2, b=0.1, a=1.0)
BODY = ColorRGBA(r=0.2, g=0.4, b=0.9, a=1.0)
POLYGON = ColorRGBA(r=0.9, g=0.8, b=0.1, a=1.0)
COG = ColorRGBA(r=0.0, g=0.0, b=0.0, a=1.0)


def _marker(stamp, frame_id: str, marker_id: int, kind: int, scale: float, color: ColorRGBA) -> Marker:
    m = Marker()
    m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.ns = NAMESPACE
    m.id = marker_id
    m.type = kind
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = scale
    m.color = color
    return m


def _points(xy) -> list[Point]:
    return [Point(x=float(p[0]), y=float(p[1]), z=0.0) for p in np.asarray(xy, dtype=float).reshape(-1, 2)]


def shape_markers(stamp, frame_id: str, centres, lifted, polygon, cog) -> MarkerArray:
    """Build the marker array of one shape.

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time
        Header stamp.
    frame_id : str
        Frame of every point (the mocap frame).
    centres : array_like, shape (n + 1, 2)
        Head point p_0 and link centres p_1..p_n [m]; wheel pair i sits at p_i.
    lifted : sequence of bool, length n
        Wheel pair i lifted.
    polygon : array_like, shape (m, 2)
        Support polygon vertices in order [m] (empty: no polygon marker content).
    cog : array_like, shape (2,)
        Centre of gravity [m].
    """
    centres = np.asarray(centres, dtype=float).reshape(-1, 2)
    body = _marker(stamp, frame_id, 0, Marker.LINE_STRIP, 0.02, BODY)
    body.points = _points(centres)
    wheels = _marker(stamp, frame_id, 1, Marker.SPHERE_LIST, 0.05, GROUNDED)
    wheels.points = _points(centres[1:])
    wheels.colors = [LIFTED if up else GROUNDED for up in lifted]
    hull = _marker(stamp, frame_id, 2, Marker.LINE_STRIP, 0.01, POLYGON)
    poly = np.asarray(polygon, dtype=float).reshape(-1, 2)
    if len(poly):
        hull.points = _points(np.vstack([poly, poly[:1]]))
    centre = _marker(stamp, frame_id, 3, Marker.SPHERE, 0.04, COG)
    cog = np.asarray(cog, dtype=float)
    centre.pose.position.x = float(cog[0])
    centre.pose.position.y = float(cog[1])
    return MarkerArray(markers=[body, wheels, hull, centre])
