"""The physics model (sim_world/urdf_merge.py): the same moving bodies as the full TIAGo, fewer
links and joints; a merge keeps mass, centre of mass and inertia."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pybullet
import pytest

from sim_world import tiago
from sim_world.urdf_merge import physics_model, subtree
from sim_world.world import SimWorld
from sim_world.world_config import WorldConfig

TWO_BOXES = """<robot name="two">
  <link name="a"><inertial><origin xyz="0 0 0"/><mass value="2.0"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.3"/></inertial>
    <collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="b"><inertial><origin xyz="0.1 0 0"/><mass value="1.0"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/></inertial>
    <collision><origin xyz="0.1 0 0"/><geometry><box size="0.1 0.1 0.1"/></geometry>
    </collision></link>
  <link name="c"><inertial><mass value="0.5"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="ab" type="fixed"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 0.5" rpy="0 0 1.5707963267948966"/></joint>
  <joint name="bc" type="revolute"><parent link="b"/><child link="c"/>
    <origin xyz="0.2 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>"""


def test_a_merge_adds_mass_centre_and_inertia_and_moves_shapes_and_child_joints() -> None:
    root = ET.fromstring(physics_model(TWO_BOXES, movable=("bc",), keep=()))
    assert [link.get("name") for link in root.findall("link")] == ["a", "c"]
    inertial = root.find("link/inertial")
    assert float(inertial.find("mass").get("value")) == pytest.approx(3.0)
    # b's centre: its frame is 0.5 m up and turned 90 deg about z, so its x offset is world y.
    com = np.array([float(v) for v in inertial.find("origin").get("xyz").split()])
    assert com == pytest.approx([0.0, 0.1 / 3, 0.5 / 3])
    inertia = inertial.find("inertia")
    d_a, d_b = np.array([0.0, -0.1 / 3, -0.5 / 3]), np.array([0.0, 0.2 / 3, 1.0 / 3])
    # b's inertia turned by 90 deg about z swaps its ixx and iyy.
    expected_zz = 0.3 + 0.03 + 2.0 * (d_a[0] ** 2 + d_a[1] ** 2) + 1.0 * (d_b[0] ** 2 + d_b[1] ** 2)
    expected_xx = 0.1 + 0.02 + 2.0 * (d_a[1] ** 2 + d_a[2] ** 2) + 1.0 * (d_b[1] ** 2 + d_b[2] ** 2)
    expected_yz = -(2.0 * d_a[1] * d_a[2] + 1.0 * d_b[1] * d_b[2])
    assert float(inertia.get("izz")) == pytest.approx(expected_zz)
    assert float(inertia.get("ixx")) == pytest.approx(expected_xx)
    assert float(inertia.get("iyz")) == pytest.approx(expected_yz)
    shapes = root.find("link").findall("collision")
    assert len(shapes) == 2  # a's own and b's, moved into a's frame
    moved = shapes[1].find("origin")
    assert [float(v) for v in moved.get("xyz").split()] == pytest.approx([0.0, 0.1, 0.5])
    assert [float(v) for v in moved.get("rpy").split()] == pytest.approx([0.0, 0.0, np.pi / 2])
    joint = root.find("joint")
    assert joint.find("parent").get("link") == "a"
    assert [float(v) for v in joint.find("origin").get("xyz").split()] == \
        pytest.approx([0.0, 0.2, 0.5])


def test_without_visuals_no_link_keeps_a_visual_shape() -> None:
    text = TWO_BOXES.replace("<collision>", "<visual><geometry><sphere radius='0.1'/></geometry>"
                                            "</visual><collision>")
    assert ET.fromstring(physics_model(text, movable=("bc",), keep=())).findall("link/visual")
    root = ET.fromstring(physics_model(text, movable=("bc",), keep=(), visuals=False))
    assert not root.findall("link/visual")
    assert len(root.findall("link/collision")) == 2


def test_joints_outside_movable_become_fixed_and_kept_links_stay() -> None:
    root = ET.fromstring(physics_model(TWO_BOXES, movable=(), keep=("b",)))
    assert [link.get("name") for link in root.findall("link")] == ["a", "b"]
    assert [joint.get("name") for joint in root.findall("joint")] == ["ab"]


def test_a_subtree_keeps_its_root_and_what_hangs_below() -> None:
    root = ET.fromstring(subtree(TWO_BOXES, root="b"))
    assert [link.get("name") for link in root.findall("link")] == ["b", "c"]
    assert [joint.get("name") for joint in root.findall("joint")] == ["bc"]
    leaf = ET.fromstring(subtree(TWO_BOXES, root="c"))
    assert [link.get("name") for link in leaf.findall("link")] == ["c"]
    assert not leaf.findall("joint")
    with pytest.raises(ValueError, match="no link 'd'"):
        subtree(TWO_BOXES, root="d")


def test_the_hand_model_weighs_what_the_wrist_carries() -> None:
    """The hand alone (the kinematic-arm physics) has the mass of every link of the full URDF
    from arm_7_link down, and only the fingers move."""
    full = ET.fromstring(tiago.build_urdf_text())
    below = ET.fromstring(subtree(tiago.build_urdf_text(), root=tiago.HAND_ROOT))
    names = {link.get("name") for link in below.findall("link")}
    expected = sum(float(link.find("inertial/mass").get("value"))
                   for link in full.findall("link") if link.get("name") in names)
    hand = ET.fromstring(tiago.hand_urdf(visuals=False).read_text())
    assert sum(float(link.find("inertial/mass").get("value"))
               for link in hand.findall("link")) == pytest.approx(expected)
    movable = [joint.get("name") for joint in hand.findall("joint")
               if joint.get("type") != "fixed"]
    assert movable == list(tiago.FINGER_JOINTS)
    assert {link.get("name") for link in hand.findall("link")} == \
        {tiago.HAND_ROOT, *tiago.KEPT_FIXED_LINKS, "gripper_left_finger_link",
         "gripper_right_finger_link"}


def _torso_links(world: SimWorld) -> list[int]:
    """The links the torso lift carries (every link below it)."""
    bullet, body = world.bullet, world.robot_id

    def below_torso(index: int) -> bool:
        while index != -1:
            if index == world._joint["torso_lift_joint"]:
                return True
            index = bullet.getJointInfo(body, index)[16]
        return False

    return [index for index in range(bullet.getNumJoints(body)) if below_torso(index)]


def _mass_and_centre(world: SimWorld) -> tuple[float, np.ndarray]:
    """Mass and world centre of mass of everything the torso lift carries."""
    bullet, body = world.bullet, world.robot_id
    links = _torso_links(world)
    masses = np.array([bullet.getDynamicsInfo(body, index)[0] for index in links])
    centres = np.array([bullet.getLinkState(body, index, computeForwardKinematics=True)[0]
                        for index in links])
    return float(masses.sum()), masses @ centres / masses.sum()


def test_the_physics_model_moves_the_same_bodies_as_the_full_tiago() -> None:
    full = SimWorld(seed=0)  # the reference physics: the full URDF
    merged = SimWorld(seed=0, config=WorldConfig(physics="fast"))
    try:
        movable = [merged.bullet.getJointInfo(merged.robot_id, index)[1].decode()
                   for index in range(merged.bullet.getNumJoints(merged.robot_id))
                   if merged.bullet.getJointInfo(merged.robot_id, index)[2] != pybullet.JOINT_FIXED]
        assert sorted(movable) == sorted(tiago.MOVING_JOINTS)
        assert merged.bullet.getNumJoints(merged.robot_id) < full.bullet.getNumJoints(full.robot_id)
        for q in merged.poses.values():
            for world in (full, merged):
                world.reset_configuration(q, opening=0.02)
            assert merged.gripper_pose().position == pytest.approx(full.gripper_pose().position,
                                                                   abs=1e-9)
            for pad_full, pad_merged in zip(full._pad_states(), merged._pad_states(), strict=True):
                assert pad_merged.position == pytest.approx(pad_full.position, abs=1e-9)
                assert pad_merged.rotation == pytest.approx(pad_full.rotation, abs=1e-9)
            # The head is held (merged into the torso lift): the lift carries the same mass
            # with the same centre (the head at its zero, where the full model's rests here).
            mass_full, centre_full = _mass_and_centre(full)
            mass_merged, centre_merged = _mass_and_centre(merged)
            assert mass_merged == pytest.approx(mass_full, rel=1e-9)
            assert centre_merged == pytest.approx(centre_full, abs=1e-9)
    finally:
        full.close()
        merged.close()
