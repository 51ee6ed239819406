"""The physics model of a URDF: joints that never move frozen, fixed links merged into parents.

Bullet's multibody solver works on every degree of freedom and every link of a body, whether
it can touch anything or not. ``physics_model`` turns a URDF into the smaller body Bullet
needs: the joints not in ``movable`` become fixed (a joint held by its controller), and every
fixed link not in ``keep`` is merged into its parent: its mass and inertia are added (parallel
axis theorem), its visual and collision shapes move with their poses, and its child joints are
re-attached to the parent with composed origins. The merged model has the same rigid bodies
and the same mass distribution; only links nothing reads are gone. Bullet's own
``URDF_MERGE_FIXED_LINKS`` merges every fixed link, also the ones whose contacts and poses
are read (the pads, the grasp frame), which is why the merge is done here.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Collection

import numpy as np


def physics_model(text: str, *, movable: Collection[str], keep: Collection[str],
                  visuals: bool = True) -> str:
    """The URDF ``text`` with joints outside ``movable`` fixed and fixed links outside
    ``keep`` merged into their parents; without ``visuals`` (nothing draws Bullet's bodies, as
    in DIRECT mode), no visual shapes: loading the meshes is most of a load's time."""
    root = ET.fromstring(text)
    if not visuals:
        for link in root.findall("link"):
            for visual in link.findall("visual"):
                link.remove(visual)
    for joint in root.findall("joint"):
        if joint.get("type") != "fixed" and joint.get("name") not in movable:
            joint.set("type", "fixed")
    while (joint := _mergeable(root, keep)) is not None:
        _merge(root, joint)
    return ET.tostring(root, encoding="unicode")


def subtree(text: str, *, root: str) -> str:
    """The URDF ``text`` cut to the link ``root`` and everything below it; ``root`` becomes
    the model's base link (the joint that carried it is dropped)."""
    tree = ET.fromstring(text)
    below = {root}
    joints = tree.findall("joint")
    grew = True
    while grew:
        grew = False
        for joint in joints:
            if _parent(joint) in below and _child(joint) not in below:
                below.add(_child(joint))
                grew = True
    if root not in {link.get("name") for link in tree.findall("link")}:
        raise ValueError(f"the URDF has no link {root!r}")
    for link in tree.findall("link"):
        if link.get("name") not in below:
            tree.remove(link)
    for joint in joints:
        if _parent(joint) not in below:
            tree.remove(joint)
    return ET.tostring(tree, encoding="unicode")


def _mergeable(root: ET.Element, keep: Collection[str]) -> ET.Element | None:
    for joint in root.findall("joint"):
        if joint.get("type") == "fixed" and _child(joint) not in keep:
            return joint
    return None


def _child(joint: ET.Element) -> str:
    return joint.find("child").get("link")


def _parent(joint: ET.Element) -> str:
    return joint.find("parent").get("link")


def _link(root: ET.Element, name: str) -> ET.Element:
    return next(link for link in root.findall("link") if link.get("name") == name)


def _merge(root: ET.Element, joint: ET.Element) -> None:
    """Move the joint's child link into its parent and drop the joint."""
    parent, child = _link(root, _parent(joint)), _link(root, _child(joint))
    transform = _origin(joint)
    for element in child:
        if element.tag in ("visual", "collision"):
            _set_origin(element, transform @ _origin(element))
            parent.append(element)
    _add_inertia(parent, child, transform)
    for other in root.findall("joint"):
        if _parent(other) == child.get("name"):
            other.find("parent").set("link", parent.get("name"))
            _set_origin(other, transform @ _origin(other))
    root.remove(joint)
    root.remove(child)


def _add_inertia(parent: ET.Element, child: ET.Element, transform: np.ndarray) -> None:
    """The parent's inertial becomes the two bodies' combined one (in the parent frame)."""
    bodies = [_inertia(parent, np.eye(4)), _inertia(child, transform)]
    bodies = [body for body in bodies if body[0] > 0.0]
    if not bodies:
        return
    mass = sum(m for m, _, _ in bodies)
    com = sum(m * c for m, c, _ in bodies) / mass
    inertia = np.zeros((3, 3))
    for m, c, tensor in bodies:
        d = c - com
        inertia += tensor + m * (d @ d * np.eye(3) - np.outer(d, d))
    for old in parent.findall("inertial"):
        parent.remove(old)
    inertial = ET.SubElement(parent, "inertial")
    ET.SubElement(inertial, "origin", xyz=" ".join(repr(float(v)) for v in com), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=repr(float(mass)))
    keys = {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2),
            "izz": (2, 2)}
    ET.SubElement(inertial, "inertia",
                  **{key: repr(float(inertia[index])) for key, index in keys.items()})


def _inertia(link: ET.Element, transform: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre of mass, inertia tensor about it) of a link in the frame ``transform``
    maps its own frame to."""
    inertial = link.find("inertial")
    if inertial is None or inertial.find("mass") is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    pose = transform @ _origin(inertial)
    values = {key: float(inertial.find("inertia").get(key, 0.0))
              for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    tensor = np.array([[values["ixx"], values["ixy"], values["ixz"]],
                       [values["ixy"], values["iyy"], values["iyz"]],
                       [values["ixz"], values["iyz"], values["izz"]]])
    rotation = pose[:3, :3]
    return float(inertial.find("mass").get("value")), pose[:3, 3], rotation @ tensor @ rotation.T


def _origin(element: ET.Element) -> np.ndarray:
    """The 4x4 pose of an element's ``<origin>`` (identity without one)."""
    origin = element.find("origin")
    pose = np.eye(4)
    if origin is not None:
        pose[:3, 3] = [float(v) for v in origin.get("xyz", "0 0 0").split()]
        pose[:3, :3] = _rpy_matrix(*(float(v) for v in origin.get("rpy", "0 0 0").split()))
    return pose


def _set_origin(element: ET.Element, pose: np.ndarray) -> None:
    origin = element.find("origin")
    if origin is None:
        origin = ET.Element("origin")
        element.insert(0, origin)
    origin.set("xyz", " ".join(repr(float(v)) for v in pose[:3, 3]))
    origin.set("rpy", " ".join(repr(float(v)) for v in _matrix_rpy(pose[:3, :3])))


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _matrix_rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    pitch = float(np.arcsin(np.clip(-rotation[2, 0], -1.0, 1.0)))
    if abs(rotation[2, 0]) < 1.0 - 1e-12:
        roll = float(np.arctan2(rotation[2, 1], rotation[2, 2]))
        yaw = float(np.arctan2(rotation[1, 0], rotation[0, 0]))
    else:  # gimbal lock: put the whole rotation about z into yaw
        roll = 0.0
        yaw = float(np.arctan2(-rotation[0, 1], rotation[1, 1]))
    return roll, pitch, yaw
