"""The simulated world: TIAGo with Myrmex gripper, a table, one held object; it is a Robot.

``SimWorld`` implements ``placing_bt.robot.Robot`` for PyBullet (DIRECT, one client per world,
so several worlds may live in one process). Physics runs at 200 Hz; the pads and the wrist F/T
are sampled at exactly 100 Hz of sim time. ``start_handover`` / ``handover`` put an object in
the hand (settings that held, docs/SIMULATION.md: force-limited position control of both
fingers coupled by a gear constraint, combined friction ~1, friction anchors, 100 solver
iterations). Ground truth ("mocap"): ``object_pose``, ``true_R_gripper_placing``,
``object_table_contact``. Household tasks: ``keep_object`` leaves the placed object simulated
on the table (the next handover brings a new one), ``put_on_table`` stands scenery there,
``object_states`` and ``objects_near`` are the ground truth of every object outside the gripper.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet

from placing_bt.robot import ARM_JOINTS, TORSO_JOINT, Pose, Robot, TactileFrame
from placing_bt.scene import TableBox
from sim_world import tiago
from sim_world.arm import KinematicArm, SimulatedArm
from sim_world.contact_loads import gripper_wrench, pad_forces
from sim_world.handover import (  # noqa: F401 - HandoverSpec/HandoverError/MAX_IN_HAND_DEG re-exported
    MAX_IN_HAND_DEG,
    HandoverError,
    HandoverProcess,
    HandoverSpec,
    handover_placement,
    quaternion_xyzw,
)
from sim_world.myrmex import DistanceFn, MyrmexConfig, MyrmexPads, PadState
from sim_world.object_bodies import create_body
from sim_world.objects import Catalogue, ObjectSpec, load_catalogue
from sim_world.physics_client import PhysicsClient
from sim_world.physics_settings import (
    PhysicsSettings,
    UnknownPhysics,
    physics_settings,
)
from sim_world.sample import Sample, link_pose, object_distance, pad_normal_forces, pad_states
from sim_world.sensor_profiles import (
    UnknownProfile,
    sensor_profile,
)
from sim_world.world_config import (
    WorldConfig,
    load_placing_poses,
)

PAD_FRICTION = 1.0
TABLE_FRICTION = 0.6


@dataclass(frozen=True)
class KeptObject:
    """An object left in the world after its task (``SimWorld.keep_object``, ``put_on_table``)."""

    body: int
    spec: ObjectSpec


@dataclass(frozen=True)
class ObjectState:
    """Ground truth of an object outside the gripper: its frame's position, its placing
    normal's tilt from world up, whether it touches the table."""

    name: str
    position: np.ndarray
    tilt_rad: float
    on_table: bool


class SimWorld:
    """PyBullet TIAGo + Myrmex gripper + table + object; a ``placing_bt.robot.Robot``."""

    def __init__(self, *, seed: int = 0, config: WorldConfig | None = None,
                 catalogue: Catalogue | None = None, gui: bool = False) -> None:
        self.config = config or WorldConfig()
        self.catalogue = catalogue if catalogue is not None else load_catalogue()
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        mode = pybullet.GUI if gui else pybullet.DIRECT
        self._gui = gui
        self.bullet = PhysicsClient(connection_mode=mode)
        self._urdf = tiago.robot_urdf()
        self.poses = load_placing_poses()
        self._steps = 0
        self._steps_per_sample = round(self.config.sample_period / self.config.dt)
        self.handover_spec: HandoverSpec | None = None
        self._handover: HandoverProcess | None = None
        self.release_height: float | None = None  # m above the table when commanded open
        self.release_time: float | None = None
        self.physics_settings: PhysicsSettings = physics_settings(self.config.physics)
        self._build()
        self.profile = sensor_profile(self.config.sensor)
        self.pads = MyrmexPads(pad_thickness=tiago.PAD_SIZE[1], config=self._pad_config(),
                               seed=seed)
        self.object_id: int | None = None
        self.object_spec: ObjectSpec | None = None
        # Objects left on the table (keep_object, put_on_table): simulated, never handed over.
        self.kept_objects: list[KeptObject] = []
        self._wrench_tare = np.zeros(6)
        self.sensor_hooks: list = []  # callables (world, TactileFrame) -> TactileFrame (faults)
        self.wrench_hooks: list = []  # callables (world, wrench (6,)) -> wrench (faults)
        # Wall seconds spent computing the frames read so far (the readers pay for them:
        # bench episode tells them apart from the executive's own ticking).
        self.frame_seconds = 0.0
        self._sample()

    # ------------------------------------------------------------------ sensor profile
    @property
    def sensor(self) -> str:
        """The name of the sensor-and-grasp profile in use."""
        return self.profile.name

    def _pad_config(self) -> MyrmexConfig:
        if self.config.myrmex is not None and self.profile.name == self.config.sensor:
            return self.config.myrmex
        return self.profile.myrmex

    def use_sensor(self, name: str) -> None:
        """Switch the sensor-and-grasp profile (takes effect at the next handover)."""
        try:
            profile = sensor_profile(name)
        except UnknownProfile as error:
            raise HandoverError(str(error)) from None
        if profile is not self.profile:
            self.profile = profile
            self.pads = MyrmexPads(pad_thickness=tiago.PAD_SIZE[1],
                                   config=self._pad_config(), seed=self.seed)

    # ------------------------------------------------------------------ physics settings
    @property
    def physics(self) -> str:
        """The name of the physics settings in use (sim_world/physics_settings.py)."""
        return self.physics_settings.name

    def use_physics(self, name: str) -> None:
        """Switch the physics settings: the world is rebuilt (robot, table) with them, so
        only before anything is left on the table (HandoverError otherwise)."""
        try:
            settings = physics_settings(name)
        except UnknownPhysics as error:
            raise HandoverError(str(error)) from None
        if settings is self.physics_settings:
            return
        if self.kept_objects:
            raise HandoverError(f"physics '{name}' asked for with objects on the table "
                                f"(physics '{self.physics}'): the physics is chosen before "
                                "the first object is left on the table")
        self.remove_object()
        self.physics_settings = settings
        self._build()

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        b = self.bullet
        b.resetSimulation()
        b.setGravity(0, 0, -9.81)
        settings = self.physics_settings
        b.setPhysicsEngineParameter(fixedTimeStep=self.config.dt,
                                    numSolverIterations=settings.solver_iterations,
                                    solverResidualThreshold=settings.solver_residual_threshold,
                                    enableConeFriction=int(settings.cone_friction),
                                    deterministicOverlappingPairs=1)
        if settings.kinematic_arm:
            self.robot_id = b.loadURDF(str(tiago.hand_urdf(visuals=self._gui)),
                                       flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        else:
            model = (tiago.robot_urdf(physics=True, visuals=self._gui)
                     if settings.merged_model else self._urdf)
            self.robot_id = b.loadURDF(str(model), useFixedBase=True,
                                       flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        self._joint = {}
        self._link = {}
        for index in range(b.getNumJoints(self.robot_id)):
            info = b.getJointInfo(self.robot_id, index)
            self._joint[info[1].decode()] = index
            self._link[info[12].decode()] = index
        self._fingers = [self._joint["gripper_left_finger_joint"],
                         self._joint["gripper_right_finger_joint"]]
        self._pad_links = [self._link["gripper_left_pad_link"],
                           self._link["gripper_right_pad_link"]]
        self._grasp_link = self._link["gripper_grasping_frame"]
        self._gripper_links = {self._link[name] for name in (
            "gripper_link", "gripper_left_finger_link", "gripper_right_finger_link",
            "gripper_left_pad_link", "gripper_right_pad_link")}
        for link in self._pad_links:
            b.changeDynamics(self.robot_id, link, lateralFriction=PAD_FRICTION,
                             frictionAnchor=1)
        gear = b.createConstraint(self.robot_id, self._fingers[0], self.robot_id,
                                  self._fingers[1], pybullet.JOINT_GEAR, [0, 1, 0],
                                  [0, 0, 0], [0, 0, 0])
        b.changeConstraint(gear, gearRatio=-1, maxForce=1000, erp=0.2)
        # Disable the default velocity motors on every joint, then drive ours explicitly.
        for index in range(b.getNumJoints(self.robot_id)):
            b.setJointMotorControl2(self.robot_id, index, pybullet.VELOCITY_CONTROL, force=0)
        self.arm: SimulatedArm | KinematicArm
        if settings.kinematic_arm:
            self.arm = KinematicArm(bullet=b, hand=self.robot_id, dt=self.config.dt,
                                    torso_max_velocity=self.config.torso_max_velocity)
        else:
            self.arm = SimulatedArm(bullet=b, robot=self.robot_id,
                                    arm_max_force=self.config.arm_max_force,
                                    torso_max_velocity=self.config.torso_max_velocity)
        self.arm_limits, self.torso_limits = self.arm.arm_limits, self.arm.torso_limits
        self.table_id = self._build_table() if self.config.table.present else None
        first = next(iter(self.poses.values()))
        self.reset_configuration(first, opening=tiago.FINGER_TRAVEL)

    def _build_table(self) -> int:
        box = self.config.table.box()
        half, centre = list(box.half_size), list(box.centre)
        b = self.bullet
        shape = b.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
        visual = b.createVisualShape(pybullet.GEOM_BOX, halfExtents=half,
                                     rgbaColor=[0.55, 0.4, 0.3, 1])
        body = b.createMultiBody(0, shape, visual, centre)
        b.changeDynamics(body, -1, lateralFriction=TABLE_FRICTION)
        return body

    def remove_table(self) -> None:
        if self.table_id is not None:
            self.bullet.removeBody(self.table_id)
            self.table_id = None

    def move_table(self, dz: float) -> None:
        if self.table_id is not None:
            pos, orn = self.bullet.getBasePositionAndOrientation(self.table_id)
            self.bullet.resetBasePositionAndOrientation(self.table_id,
                                                        [pos[0], pos[1], pos[2] + dz], orn)

    def reset_configuration(self, q: np.ndarray, opening: float) -> None:
        """Teleport torso + arm to ``q`` (8,) and the fingers to ``opening``, holding there."""
        self.arm.reset(np.asarray(q, dtype=float))
        for index in self._fingers:
            self.bullet.resetJointState(self.robot_id, index, opening)
        self.command_torso(float(q[0]))
        self.command_arm(q[1:])
        self.command_gripper(opening, force=50.0)

    # ------------------------------------------------------------------ clock
    def time(self) -> float:
        return self._steps * self.config.dt

    def step(self) -> None:
        """One physics step; samples the sensors on every 10 ms boundary."""
        if self._handover is not None:
            self._handover.before_step(self)
        self.arm.before_step()
        self.bullet.stepSimulation()
        self._steps += 1
        if self._steps % self._steps_per_sample == 0:
            self._sample()

    def advance(self, duration: float) -> None:
        for _ in range(max(1, round(duration / self.config.dt))):
            self.step()

    # ------------------------------------------------------------------ proprioception
    def arm_positions(self) -> np.ndarray:
        return self.arm.arm_positions()

    def torso_position(self) -> float:
        return self.arm.torso_position()

    def configuration(self) -> np.ndarray:
        """Torso + 7 arm joints (8,), the IK's configuration vector."""
        return np.concatenate([[self.torso_position()], self.arm_positions()])

    def finger_opening(self) -> float:
        states = self.bullet.getJointStates(self.robot_id, self._fingers)
        return float(np.mean([s[0] for s in states]))

    def finger_positions(self) -> tuple[float, float]:
        states = self.bullet.getJointStates(self.robot_id, self._fingers)
        return states[0][0], states[1][0]

    def link_pose(self, link: int) -> Pose:
        return self._link_pose(self.bullet.getLinkState(self.robot_id, link,
                                                        computeForwardKinematics=True))

    def _link_pose(self, state: tuple) -> Pose:
        """The link frame of a ``getLinkState(s)`` row (world)."""
        return link_pose(state)

    def gripper_pose(self) -> Pose:
        return self.link_pose(self._grasp_link)

    def wrist_pose(self) -> Pose:
        return self.arm.wrist_pose()

    def joint_states(self) -> dict[str, float]:
        """Every movable joint's position, by name (for the recording's URDF animation)."""
        fingers = self.bullet.getJointStates(self.robot_id, self._fingers)
        return {TORSO_JOINT: self.torso_position(),
                **dict(zip(ARM_JOINTS, self.arm_positions().tolist(), strict=True)),
                **{name: state[0] for name, state in zip(tiago.FINGER_JOINTS, fingers,
                                                        strict=True)}}

    # ------------------------------------------------------------------ commands
    def command_arm(self, positions: np.ndarray) -> None:
        self.arm.command_arm(np.clip(np.asarray(positions, dtype=float), self.arm_limits.lower,
                                     self.arm_limits.upper))

    def command_torso(self, position: float) -> None:
        position = float(np.clip(position, *self.torso_limits))
        self.arm.command_torso(position)

    def command_gripper(self, opening: float, force: float | None = None) -> None:
        force = self.config.grip_force if force is None else force
        opening = float(np.clip(opening, 0.0, tiago.FINGER_TRAVEL))
        self._note_release(opening)
        for index in self._fingers:
            self.bullet.setJointMotorControl2(self.robot_id, index, pybullet.POSITION_CONTROL,
                                              targetPosition=opening, force=force,
                                              maxVelocity=self.config.finger_max_velocity)

    def _note_release(self, opening: float) -> None:
        """The first command to open beyond the held grasp is the release: note its height."""
        if (self.release_height is None and self.handover_state == "held"
                and self.object_id is not None and opening > self.finger_opening()):
            self.release_height = self.object_height_above_table()
            self.release_time = self.time()

    def object_height_above_table(self) -> float:
        """The held object's lowest point above the table top, m (bounding boxes; a removed
        table counts at its nominal height)."""
        if self.object_id is None:
            return 0.0
        bottom = self.bullet.getAABB(self.object_id)[0][2]
        top = (self.bullet.getAABB(self.table_id)[1][2] if self.table_id is not None
               else self.config.table.height)
        return float(bottom - top)

    # ------------------------------------------------------------------ sensors
    def _sample(self) -> None:
        """Take the 100 Hz sample of both pads and the wrist F/T (one contact query each),
        computed when read (sim_world/sample.py). Mesh objects (their distances are ray tests
        against the live world) and sensor hooks (they may read the world) compute the frame
        at once; wrench hooks, the wrench."""
        contacts = self._gripper_contacts()
        # Both pads and the grasp frame from one forward-kinematics query.
        links = self.bullet.getLinkStates(self.robot_id, [*self._pad_links, self._grasp_link],
                                          computeForwardKinematics=True)
        stamp = self.time()
        loads = pad_normal_forces(contacts, pad_links=self._pad_links, object_id=self.object_id)
        noise = None
        if self.config.wrench_noise_sd > 0:
            noise = self._wrench_noise()
        self._latest = sample = Sample(
            stamp=stamp, contacts=contacts, links=links, pad_links=self._pad_links,
            object_id=self.object_id, model=self.pads, draws=self.pads.draw(loads, stamp),
            distance=self._distance_now(), wrench_noise=noise, tare=self._wrench_tare)
        if self.sensor_hooks or (self.object_spec is not None
                                 and self.object_spec.shape == "mesh"):
            frame = sample.frame()
            for hook in self.sensor_hooks:
                frame = hook(self, frame)
            sample.keep_frame(frame)
        if self.wrench_hooks:
            wrench = sample.wrench()
            for wrench_hook in self.wrench_hooks:
                wrench = wrench_hook(self, wrench)
            sample.keep_wrench(wrench)

    def tactile(self) -> TactileFrame:
        sample = self._latest
        if sample.frame_computed:
            return sample.frame()
        started = time.perf_counter()
        frame = sample.frame()
        self.frame_seconds += time.perf_counter() - started
        return frame

    def wrench(self) -> np.ndarray:
        return self._latest.wrench()

    def _gripper_contacts(self) -> list[tuple]:
        """Every contact point between a gripper link and the object or the table."""
        points: list[tuple] = []
        for other in (self.object_id, self.table_id):
            if other is not None:
                points.extend(p for p in self.bullet.getContactPoints(self.robot_id, other)
                              if p[3] in self._gripper_links)
        return points

    def _pad_states(self, contacts: list[tuple] | None = None, *,
                    links: list[tuple] | None = None) -> tuple[PadState, PadState]:
        """Both pads' poses (``links``: their ``getLinkStates`` rows, queried if None) and
        contact loads (``contacts``: ``_gripper_contacts()``, queried if None)."""
        contacts = self._gripper_contacts() if contacts is None else contacts
        if links is None:
            links = self.bullet.getLinkStates(self.robot_id, self._pad_links,
                                              computeForwardKinematics=True)
        return pad_states(contacts, links, pad_links=self._pad_links, object_id=self.object_id)

    def _pad_contact_forces(self, link: int) -> tuple[float, np.ndarray, float]:
        return pad_forces(self._gripper_contacts(), link, self.object_id)

    def _distance(self, points: np.ndarray, inward: np.ndarray) -> np.ndarray:
        """The pads' ``DistanceFn`` against the object where it is now."""
        return self._distance_now()(points, inward)

    def _distance_now(self) -> DistanceFn:
        """The pads' ``DistanceFn`` against the held object where it is at this instant."""
        return object_distance(self.bullet, self.object_id, self.object_spec)

    def _wrench_from(self, contacts: list[tuple], *, gripper: Pose | None = None) -> np.ndarray:
        """Wrist F/T: the contact loads on the gripper, in the gripper frame, about its origin
        (``gripper``: the grasp frame, when the caller has already queried it).

        Bullet's joint reaction forces on a fixed joint drift with the torso's velocity (about
        2 N at 2.9 cm/s with nothing held), which would trip a 1.2 N contact detector on its
        own. A tared F/T sensor on a slowly moving arm measures what the environment puts on
        the tool, so that is what is summed here (inertial terms are below 0.1 N at the
        accelerations used). The gripper's own weight is tared away by construction.
        """
        wrench = gripper_wrench(contacts, self.gripper_pose() if gripper is None else gripper)
        if self.config.wrench_noise_sd > 0:
            wrench = wrench + self._wrench_noise()
        return wrench - self._wrench_tare

    def _wrench_noise(self) -> np.ndarray:
        """One reading's F/T noise (forces, then torques at a tenth of the force's spread)."""
        sd = self.config.wrench_noise_sd
        return self._rng.normal(0.0, [sd] * 3 + [sd / 10] * 3)

    @property
    def wrench_tare(self) -> np.ndarray:
        """What ``wrench()`` subtracts: the reading at the last tare (zeros before the first),
        so that ``wrench() + wrench_tare`` is what an untared sensor would read."""
        return self._wrench_tare.copy()

    def tare_wrench(self) -> None:
        self._wrench_tare = np.zeros(6)
        self._wrench_tare = self._wrench_from(self._gripper_contacts())
        self._latest.keep_wrench(np.zeros(6))  # the latest sample reads zero, tared

    # ------------------------------------------------------------------ kinematics
    def kinematics_urdf(self) -> Path:
        return self._urdf

    def placing_configurations(self) -> dict[str, np.ndarray]:
        return dict(self.poses)

    def pose_configuration(self, pose: str | int) -> tuple[str, np.ndarray]:
        names = list(self.poses)
        if isinstance(pose, int) or (isinstance(pose, str) and pose.isdigit()):
            index = int(pose)
            if not 0 <= index < len(names):
                raise HandoverError(f"arm pose index {index} out of range 0..{len(names) - 1}")
            return names[index], self.poses[names[index]]
        if pose not in self.poses:
            raise HandoverError(f"unknown arm pose '{pose}'; known: {', '.join(names)}")
        return pose, self.poses[pose]

    # ------------------------------------------------------------------ objects
    def spawn_object(self, spec: ObjectSpec, position: np.ndarray,
                     rotation: np.ndarray) -> int:
        """Create the object with its frame at ``position``/``rotation`` (world)."""
        self.remove_object()
        body = create_body(self.bullet, spec, position, rotation)
        self.object_id, self.object_spec = body, spec
        return body

    def remove_object(self) -> None:
        if self.object_id is not None:
            self.bullet.removeBody(self.object_id)
        self.object_id, self.object_spec = None, None

    # ------------------------------------------------------------------ handover
    def start_handover(self, spec: HandoverSpec, *, gripper: Robot | None = None) -> None:
        """Begin handing an object over; it is held once ``handover_state == 'held'``.

        The fingers close through ``gripper`` (default: this world): the handover node passes
        the robot the tree talks to, so that a fault in front of it (a stuck gripper) acts.
        """
        try:
            obj = self.catalogue.get_object(spec.object)
        except KeyError as error:
            raise HandoverError(str(error.args[0])) from None
        if not np.isfinite(spec.in_hand_deg) or abs(spec.in_hand_deg) > MAX_IN_HAND_DEG:
            raise HandoverError(f"in-hand angle {spec.in_hand_deg} deg is outside "
                                f"-{MAX_IN_HAND_DEG:.0f}..{MAX_IN_HAND_DEG:.0f} deg")
        _, q = self.pose_configuration(spec.arm_pose)
        if spec.sensor is not None:
            self.use_sensor(spec.sensor)
        if spec.physics is not None:
            self.use_physics(spec.physics)
        self.handover_spec = spec
        self.release_height = None  # m above the table when first commanded open
        self.release_time = None
        self.tactile()  # the latest frame is computed with the grasp it was taken in
        self.pads.reset(spec.seed)
        self._rng = np.random.default_rng([self.seed, spec.seed])
        self._handover = HandoverProcess(spec=spec, obj=obj, q=q, start=self.time(),
                                          placement=handover_placement(
                                              spec, obj, self.profile, self._rng))
        self._handover.begin(self, fingers=gripper or self)

    @property
    def handover_state(self) -> str:
        """'none', 'closing', 'settling', 'held' or 'dropped'."""
        return "none" if self._handover is None else self._handover.state

    @property
    def handover_failure(self) -> str:
        return "" if self._handover is None else self._handover.failure

    def handover(self, spec: HandoverSpec) -> None:
        """Hand the object over and wait until it is held (for scripts and data collection)."""
        self.start_handover(spec)
        while self.handover_state not in ("held", "dropped"):
            self.step()
        if self.handover_state == "dropped":
            raise HandoverError(self.handover_failure)

    # ------------------------------------------------------------------ ground truth
    def object_pose(self) -> Pose:
        """The object frame (not its centre of mass) in the world."""
        if self.object_id is None or self.object_spec is None:
            raise RuntimeError("no object in the world")
        return self.body_pose(self.object_id, self.object_spec)

    def body_pose(self, body: int, spec: ObjectSpec) -> Pose:
        """The frame (not the centre of mass) of any object body in the world."""
        position, orientation = self.bullet.getBasePositionAndOrientation(body)
        rotation = np.array(self.bullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        origin = np.asarray(position) - rotation @ np.asarray(spec.com_offset)
        return Pose(origin, rotation)

    def object_in_gripper(self) -> Pose:
        gripper, obj = self.gripper_pose(), self.object_pose()
        rotation = gripper.rotation.T @ obj.rotation
        return Pose(gripper.rotation.T @ (obj.position - gripper.position), rotation)

    def true_R_gripper_placing(self) -> np.ndarray:
        assert self.object_spec is not None
        return self.object_in_gripper().rotation @ self.object_spec.R_object_placing

    def true_placing_normal_world(self) -> np.ndarray:
        assert self.object_spec is not None
        return (self.object_pose().rotation @ self.object_spec.R_object_placing)[:, 2]

    def mocap_R_gripper_placing(self) -> np.ndarray | None:
        return None if self.object_id is None else self.true_R_gripper_placing()

    def object_table_contact(self) -> bool:
        """True contact: a point at distance <= 0 or carrying force (not just in the margin)."""
        if self.object_id is None:
            return False
        return self._table_contact(self.object_id)

    def _table_contact(self, body: int) -> bool:
        if self.table_id is None:
            return False
        points = self.bullet.getContactPoints(body, self.table_id)
        return any(p[8] <= 0.0 or p[9] > 0.0 for p in points)

    def object_gripper_contact(self) -> bool:
        if self.object_id is None:
            return False
        return len(self.bullet.getContactPoints(self.robot_id, self.object_id)) > 0

    # ------------------------------------------------------------------ placing_bt.scene.Scene
    def table_box(self) -> TableBox | None:
        """The table as built (a moved table keeps its recorded place; a removed one: None)."""
        return self.config.table.box() if self.table_id is not None else None

    def kept_object_poses(self) -> list[tuple[ObjectSpec, Pose]]:
        return [(obj.spec, self.body_pose(obj.body, obj.spec)) for obj in self.kept_objects]

    def object_held(self) -> bool:
        return self.handover_state == "held"

    def object_clearance(self) -> float:
        """The object's lowest point above the table top (or its nominal height), m."""
        if self.object_id is None:
            return 0.0
        bottom = self.bullet.getAABB(self.object_id)[0][2]
        top = (self.bullet.getAABB(self.table_id)[1][2] if self.table_id is not None
               else self.config.table.height)
        return float(bottom - top)

    # ------------------------------------------------------------------ objects left on the table
    def keep_object(self) -> None:
        """Leave the current object where it is: it stays simulated (on the table, for a
        household task) and the next handover brings a new object instead of removing it."""
        if self.object_id is not None and self.object_spec is not None:
            self.kept_objects.append(KeptObject(self.object_id, self.object_spec))
        self.object_id, self.object_spec = None, None

    def put_on_table(self, name: str, xy: tuple[float, float], yaw_deg: float = 0.0) -> None:
        """Stand a catalogue object upright on the table at ``xy`` (scenery: a kept object)."""
        try:
            spec = self.catalogue.get_object(name)
        except KeyError as error:
            raise HandoverError(str(error.args[0])) from None
        yaw = np.radians(yaw_deg)
        R_world_placing = np.array([[np.cos(yaw), -np.sin(yaw), 0.0],
                                    [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
        rotation = R_world_placing @ spec.R_object_placing.T
        # Lowest point of the bounding box along world z, so that it rests on the table top.
        depth = float(np.abs(rotation[2]) @ (np.asarray(spec.size) / 2))
        position = np.array([xy[0], xy[1], self.config.table.height + depth + 1e-4])
        body = create_body(self.bullet, spec, position, rotation)
        self.kept_objects.append(KeptObject(body, spec))

    def _free_objects(self) -> list[KeptObject]:
        """The kept objects, and the current one once it is out of the gripper."""
        free = list(self.kept_objects)
        if self.object_id is not None and self.object_spec is not None \
                and not self.object_gripper_contact():
            free.append(KeptObject(self.object_id, self.object_spec))
        return free

    def object_states(self) -> list[ObjectState]:
        """Ground truth of every object outside the gripper (kept ones, a released one)."""
        states = []
        for obj in self._free_objects():
            pose = self.body_pose(obj.body, obj.spec)
            normal = (pose.rotation @ obj.spec.R_object_placing)[:, 2]
            states.append(ObjectState(name=obj.spec.name, position=pose.position,
                                      tilt_rad=float(np.arccos(np.clip(normal[2], -1.0, 1.0))),
                                      on_table=self._table_contact(obj.body)))
        return states

    def objects_near(self, xy: tuple[float, float], radius: float) -> list[tuple[str, float]]:
        """Objects outside the gripper whose footprint (bounding box) comes within ``radius``
        of ``xy``: (name, horizontal distance, m), nearest first."""
        near = []
        for body, name in ((obj.body, obj.spec.name) for obj in self._free_objects()):
            low, high = (np.asarray(corner)[:2] for corner in self.bullet.getAABB(body))
            gap = np.maximum(np.maximum(low - np.asarray(xy), np.asarray(xy) - high), 0.0)
            distance = float(np.hypot(*gap))
            if distance <= radius:
                near.append((name, distance))
        return sorted(near, key=lambda item: item[1])

    def close(self) -> None:
        try:
            self.bullet.disconnect()
        except pybullet.error:
            pass


