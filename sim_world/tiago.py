"""The TIAGo model: example-robot-data's ``tiago_no_hand.urdf`` plus a generated Myrmex gripper.

``robot_urdf()`` writes (into the per-user cache, checked by content on every use) a URDF
with absolute mesh paths, a parallel gripper on ``wrist_ft_tool_link`` whose two prismatic
fingers carry a 95x95x6 mm Myrmex foam pad each, a ``gripper_grasping_frame`` between the
pads and a fixed ``gripper_ft_joint`` that carries the wrist F/T sensor. Geometry
(docs/SIMULATION.md): palm 40 mm along the approach axis, pad centres 150 mm from the wrist
tool frame, fingers 0..45 mm.
Every link has an ``<inertial>``: PyBullet silently gives a link without one 1 kg.
"""

from __future__ import annotations

import functools
import hashlib
import re
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from placing_bt.output_files import cached_file
from sim_world.urdf_merge import physics_model, subtree

FINGER_TRAVEL = 0.045  # m per finger
PAD_SIZE = (0.095, 0.006, 0.095)  # foam: along approach, thickness, across
PAD_CENTRE_X = 0.15  # pad centre along the approach axis from wrist_ft_tool_link
PALM_DEPTH = 0.04
BACKING_THICKNESS = 0.006

# Links whose collision shapes can matter for placing; the rest of TIAGo never reaches the
# table and colliding them would only cost time.
COLLIDING_LINKS = ("arm_4_link", "arm_5_link", "arm_6_link", "arm_7_link")

# The physics model (``physics=True``): only these joints move (the wheels and the head are
# held still), and only these fixed links stay links (their contacts and poses are read); the
# other fixed links are merged into their parents (sim_world/urdf_merge.py).
MOVING_JOINTS = ("torso_lift_joint", *(f"arm_{i}_joint" for i in range(1, 8)),
                 "gripper_left_finger_joint", "gripper_right_finger_joint")
KEPT_FIXED_LINKS = ("gripper_link", "gripper_grasping_frame", "gripper_left_pad_link",
                    "gripper_right_pad_link")
# The hand model (``hand_urdf``, the ``kinematic-arm`` physics): the wrist link and all it
# carries, with only the fingers moving; the arm and torso are kinematic (sim_world/arm.py).
HAND_ROOT = "arm_7_link"
FINGER_JOINTS = ("gripper_left_finger_joint", "gripper_right_finger_joint")


@dataclass(frozen=True)
class GripperGeometry:
    finger_travel: float = FINGER_TRAVEL
    pad_size: tuple[float, float, float] = PAD_SIZE
    pad_centre_x: float = PAD_CENTRE_X


def example_robot_data_share() -> Path:
    """The folder holding ``robots/tiago_description`` inside the example-robot-data wheel."""
    dist = metadata.distribution("example-robot-data")
    share = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data")))
    if not (share / "robots" / "tiago_description").is_dir():
        raise FileNotFoundError(f"example-robot-data has no tiago_description under {share}")
    return share


def source_urdf() -> Path:
    return example_robot_data_share() / "robots/tiago_description/robots/tiago_no_hand.urdf"


def robot_urdf(*, physics: bool = False, visuals: bool = True) -> Path:
    """The TIAGo + Myrmex gripper URDF, in the per-user cache (``placing_bt.output_files``);
    ``physics``: the model Bullet simulates (``MOVING_JOINTS`` move, fixed links merged but
    ``KEPT_FIXED_LINKS``), with its visual shapes only if ``visuals`` (a GUI draws them).

    The file is used only if its bytes are exactly the ones built now (a stale or tampered file
    would give other physics); otherwise it is rewritten atomically, never through a symlink,
    so parallel workers may race here.
    """
    data = _robot_bytes(physics=physics, visuals=visuals)
    digest = hashlib.sha256(data).hexdigest()[:16]
    return cached_file(f"tiago_myrmex_{digest}.urdf", data)


# The models' bytes are built once per process (tens of milliseconds of XML work each, and
# each world asks for them): they depend only on the installed TIAGo description.
@functools.cache
def _robot_bytes(*, physics: bool, visuals: bool) -> bytes:
    text = build_urdf_text()
    if physics:
        text = physics_model(text, movable=MOVING_JOINTS, keep=KEPT_FIXED_LINKS,
                             visuals=visuals)
    return text.encode("utf-8")


@functools.cache
def _hand_bytes(*, visuals: bool) -> bytes:
    return physics_model(subtree(build_urdf_text(), root=HAND_ROOT), movable=FINGER_JOINTS,
                         keep=KEPT_FIXED_LINKS, visuals=visuals).encode("utf-8")


def hand_urdf(*, visuals: bool = True) -> Path:
    """The hand alone, in the per-user cache like ``robot_urdf``: ``HAND_ROOT`` (its base link)
    and everything below it, the fingers moving, fixed links merged but ``KEPT_FIXED_LINKS``."""
    data = _hand_bytes(visuals=visuals)
    digest = hashlib.sha256(data).hexdigest()[:16]
    return cached_file(f"tiago_myrmex_hand_{digest}.urdf", data)


def build_urdf_text(geometry: GripperGeometry = GripperGeometry()) -> str:
    share = example_robot_data_share()
    text = source_urdf().read_text()
    text = text.replace("package://example-robot-data/", f"{share}/")
    text = _strip_collisions(text)
    text = _fix_zero_inertias(text)
    return text.replace("</robot>", gripper_xml(geometry) + "\n</robot>")


def _strip_collisions(text: str) -> str:
    """Drop collision shapes of links that never reach the table; use STL for the others."""

    def per_link(match: re.Match[str]) -> str:
        link = match.group(0)
        name = re.search(r'name="([^"]+)"', link).group(1)
        if name not in COLLIDING_LINKS:
            return re.sub(r"<collision>.*?</collision>", "", link, flags=re.S)
        visual_mesh = re.search(r'<visual>.*?<mesh filename="([^"]+)"', link, flags=re.S)
        if visual_mesh is None:
            return link
        # .dae collision meshes load poorly; the STL visual (as a convex hull) is close enough.
        return re.sub(r'(<collision>.*?<mesh filename=")[^"]+(")',
                      lambda m: m.group(1) + visual_mesh.group(1) + m.group(2), link, flags=re.S)

    return re.sub(r"<link name=.*?</link>", per_link, text, flags=re.S)


def _fix_zero_inertias(text: str) -> str:
    """The wrist F/T links ship all-zero inertias and the antennas a non-positive-definite one
    (Bullet warns on every load); give them small valid diagonal inertias."""
    zero = 'ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"'
    text = text.replace(zero, 'ixx="1e-5" ixy="0.0" ixz="0.0" iyy="1e-5" iyz="0.0" izz="1e-5"')
    antenna = ('ixx="0.00000002371" ixy="0.00000006119" ixz="0.00000001179" '
               'iyy="0.00000002833" iyz="0.00000000774" izz="0.00000003849"')
    return text.replace(antenna, 'ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"')


def _box_link(name: str, mass: float, boxes: list[tuple[tuple[float, float, float],
                                                         tuple[float, float, float]]],
              colour: str) -> str:
    """A link made of boxes (centre, size) with a box-approximation inertia."""
    shapes = []
    for centre, size in boxes:
        origin = f'<origin xyz="{centre[0]} {centre[1]} {centre[2]}" rpy="0 0 0"/>'
        geometry = f'<geometry><box size="{size[0]} {size[1]} {size[2]}"/></geometry>'
        shapes.append(f"<visual>{origin}{geometry}<material name=\"{colour}\"/></visual>")
        shapes.append(f"<collision>{origin}{geometry}</collision>")
    centre, size = boxes[0]
    ixx = mass * (size[1] ** 2 + size[2] ** 2) / 12
    iyy = mass * (size[0] ** 2 + size[2] ** 2) / 12
    izz = mass * (size[0] ** 2 + size[1] ** 2) / 12
    inertial = (f'<inertial><origin xyz="{centre[0]} {centre[1]} {centre[2]}"/>'
                f'<mass value="{mass}"/><inertia ixx="{ixx:.3e}" ixy="0" ixz="0" '
                f'iyy="{iyy:.3e}" iyz="0" izz="{izz:.3e}"/></inertial>')
    return f'<link name="{name}">{inertial}{"".join(shapes)}</link>'


def _fixed_joint(name: str, parent: str, child: str, xyz: tuple[float, float, float]) -> str:
    return (f'<joint name="{name}" type="fixed"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="0 0 0"/>'
            "</joint>")


def gripper_xml(geometry: GripperGeometry) -> str:
    """Palm, two prismatic fingers with backing plates and Myrmex pads, the grasping frame."""
    length, thickness, width = geometry.pad_size
    x = geometry.pad_centre_x
    parts = [
        '<material name="Myrmex"><color rgba="0.15 0.15 0.15 1"/></material>',
        '<material name="Aluminium"><color rgba="0.7 0.7 0.75 1"/></material>',
        _box_link("gripper_link", 0.3, [((PALM_DEPTH / 2, 0, 0), (PALM_DEPTH, 0.12, 0.06))],
                  "Aluminium"),
        _fixed_joint("gripper_ft_joint", "wrist_ft_tool_link", "gripper_link", (0, 0, 0)),
        _box_link("gripper_grasping_frame", 0.001, [((0, 0, 0), (0.001, 0.001, 0.001))],
                  "Aluminium").replace("<collision>", "<!--").replace("</collision>", "-->"),
        _fixed_joint("gripper_grasping_frame_joint", "gripper_link", "gripper_grasping_frame",
                     (x, 0, 0)),
    ]
    bar_length = x - length / 2 - PALM_DEPTH
    for side, sign in (("left", 1.0), ("right", -1.0)):
        backing_y = sign * (thickness + BACKING_THICKNESS / 2)
        parts.append(_box_link(f"gripper_{side}_finger_link", 0.1, [
            ((x, backing_y, 0), (length, BACKING_THICKNESS, width)),
            ((PALM_DEPTH + bar_length / 2, backing_y, 0), (bar_length, BACKING_THICKNESS, 0.02)),
        ], "Aluminium"))
        parts.append(
            f'<joint name="gripper_{side}_finger_joint" type="prismatic">'
            f'<parent link="gripper_link"/><child link="gripper_{side}_finger_link"/>'
            f'<origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 {sign:.0f} 0"/>'
            f'<limit effort="100" lower="0" upper="{geometry.finger_travel}" velocity="0.1"/>'
            "</joint>")
        parts.append(_box_link(f"gripper_{side}_pad_link", 0.02,
                               [((0, 0, 0), (length, thickness, width))], "Myrmex"))
        parts.append(_fixed_joint(f"gripper_{side}_pad_joint", f"gripper_{side}_finger_link",
                                  f"gripper_{side}_pad_link", (x, sign * thickness / 2, 0)))
    return "\n".join(parts)
