"""A catalogue object as a PyBullet body: its collision and visual shapes (box, cylinder, the
tessellated shapes, a mesh), its mass, frictions and collision group.

The body's base frame is its centre of mass (Bullet's rule), so the shapes are shifted by the
spec's ``com_offset``; every object is in ``OBJECT_GROUP``, which the pads' ray tests of mesh
objects filter on.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pybullet

from sim_world.handover import quaternion_xyzw
from sim_world.object_shapes import COLLISION_MARGIN, bullet_shapes
from sim_world.objects import TESSELLATED, ObjectSpec

DEFAULT_GROUP, OBJECT_GROUP, ALL_GROUPS = 1, 2, 0xFFFF


def create_body(bullet: Any, spec: ObjectSpec, position: np.ndarray,
                rotation: np.ndarray) -> int:
    """A body of ``spec`` with its frame at ``position``/``rotation`` (world); its id."""
    com = np.asarray(spec.com_offset)
    # Bullet puts a body's base frame at its centre of mass: shift the shapes by -com.
    collision, visual = _shapes(bullet, spec, frame=list(-com))
    body = bullet.createMultiBody(
        baseMass=spec.mass, baseCollisionShapeIndex=collision,
        baseVisualShapeIndex=visual, basePosition=list(position + rotation @ com),
        baseOrientation=quaternion_xyzw(rotation))
    bullet.changeDynamics(body, -1, lateralFriction=spec.friction, frictionAnchor=1,
                          rollingFriction=0.0, spinningFriction=0.001)
    bullet.setCollisionFilterGroupMask(body, -1, OBJECT_GROUP | DEFAULT_GROUP, ALL_GROUPS)
    return body


def _shapes(bullet: Any, spec: ObjectSpec, *, frame: list[float]) -> tuple[int, int]:
    """The collision and visual shapes of ``spec``, offset by ``frame``."""
    b, colour = bullet, [*spec.colour, 1]
    if spec.shape == "box":
        half = [s / 2 for s in spec.size]
        return (b.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half,
                                       collisionFramePosition=frame),
                b.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=colour,
                                    visualFramePosition=frame))
    if spec.shape == "cylinder":
        return (b.createCollisionShape(pybullet.GEOM_CYLINDER, radius=spec.radius,
                                       height=spec.size[2], collisionFramePosition=frame),
                b.createVisualShape(pybullet.GEOM_CYLINDER, radius=spec.radius,
                                    length=spec.size[2], rgbaColor=colour,
                                    visualFramePosition=frame))
    if spec.shape in TESSELLATED:
        return bullet_shapes(b, kind=spec.shape, frame=frame, colour=colour,
                             collision=spec.convex_parts(inset=COLLISION_MARGIN),
                             visual=spec.convex_parts())
    scale = [spec.mesh_scale] * 3
    return (b.createCollisionShape(pybullet.GEOM_MESH, fileName=str(spec.mesh),
                                   meshScale=scale, collisionFramePosition=frame),
            b.createVisualShape(pybullet.GEOM_MESH, fileName=str(spec.mesh),
                                meshScale=scale, rgbaColor=colour,
                                visualFramePosition=frame))
