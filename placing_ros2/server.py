"""``placing-bt serve-ros2``: the simulated TIAGo (sim_world's PyBullet world) served over ROS 2.

It publishes what TIAGo's drivers publish (``/clock``, ``/joint_states``, the wrist F/T untared
as a sensor reads it, plus ``--wrench-bias``, one image per Myrmex pad, the object's
motion-capture pose) and obeys the same
``/<controller>/joint_trajectory`` topics, with the names and QoS of the ros2 backend's config.

Lock-step, for reproducible runs: the world does not run on its own. Each step request
(``[sim] step``, JSON ``{"seq", "duration", "sent": {controller: count}, "handovers": [...]}``)
is served in order: first the trajectory messages the client had sent until then (``sent``
counts them, so none is applied a step early or late), then the handovers, then ``duration``
of simulation, then every sensor stamped with the new time, the state (``[sim] state``: the
ground truth for the handover and the placement check) and last ``/clock``. While no request
comes the latest samples are published again (same stamps), so that a client starting up, or
one that lost a best-effort sample, finds them.

``--fault`` makes the simulated robot misbehave once the descent has begun (the torso 5 mm
below its height at the handover): ``tactile-stops`` (the pads fall silent), ``ft-nan`` (the
F/T publishes NaN), ``torso-stuck`` (the torso controller ignores its commands from the
handover on), ``pause`` (the server stops answering: for killing it mid-run). On SIGTERM or
SIGINT it simulates ``--settle`` s more under the last commands and writes ``--report``: the
torso's travel in that time and whether the object is still held.
"""

from __future__ import annotations

import argparse
import json
import queue
import sys
import threading
import time as wall
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from placing_bt import interrupts
from placing_bt.output_files import write_atomically
from placing_bt.robot import ARM_JOINTS, TORSO_JOINT
from placing_ros2 import messages
from placing_ros2.config import Ros2Config, load_config
from placing_ros2.robot import FINGER_JOINTS
from placing_ros2.ros import SpinningNode, qos_profile
from py_trees_btcpp.diagnostics import BadInput

FAULTS = ("none", "tactile-stops", "ft-nan", "torso-stuck", "pause")
DESCENT_DROP = 0.005  # m below the torso's height at the handover: the descent has begun
IDLE_REPUBLISH = 0.1  # s wall without a request: publish the latest samples again
COMMAND_WAIT = 8.0  # s wall a step waits for the trajectory messages it was told of (a lost
# sample is sent again after the DDS heartbeat period, 3 s in Fast DDS)


@dataclass
class _Controller:
    joints: list[str]
    received: list[Any] = field(default_factory=list)
    applied: int = 0


class SimServer:
    """One SimWorld and its ROS 2 interface (see the module docstring)."""

    def __init__(self, *, config: Ros2Config, seed: int, fault: str = "none",
                 wrench_bias: tuple[float, ...] = (0.0,) * 6) -> None:
        from sim_world.world import SimWorld

        self.config = config
        self.fault = fault
        self.wrench_bias = np.asarray(wrench_bias, dtype=float)
        self.world = SimWorld(seed=seed)
        self._requests: queue.Queue[dict[str, Any]] = queue.Queue()
        self._lock = threading.Condition()
        self._controllers = {part: _Controller(joints=list(
            config.joints(part) if part != "torso" else [config.joints("torso")]))
            for part in ("arm", "torso", "gripper")}
        self._handovers = 0
        self._served = 0  # the last step request served (a repeated one is answered again)
        self._refused = False  # the pause fault has refused a step (said once)
        self._handover_torso: float | None = None
        self.fault_active = False
        self.descending = False
        self.stop: dict[str, float] | None = None  # the descent's stop (see _note_stop)
        self._published_torso: float | None = None
        self._published_at = 0.0
        self.events: list[str] = []
        self.cpu_steps: list[float] = []
        self._last: dict[str, Any] = {}
        self._ros = SpinningNode(name="placing_sim", use_sim_time=False)
        self._make_interfaces()
        self._publish_all()

    # ------------------------------------------------------------------ interfaces
    def _qos(self, key: str) -> Any:
        entry = self.config.qos(key)
        return qos_profile(reliability=entry.reliability, depth=entry.depth)

    def _make_interfaces(self) -> None:
        from geometry_msgs.msg import PoseStamped, WrenchStamped
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Image, JointState
        from std_msgs.msg import String
        from trajectory_msgs.msg import JointTrajectory

        config = self.config
        reliable = qos_profile(reliability="reliable", depth=100)
        self._pub = {
            "clock": self._ros.publisher(Clock, config.topic("clock"), self._qos("clock")),
            "joint_states": self._ros.publisher(JointState, config.topic("joint_states"),
                                                  self._qos("joint_states")),
            "wrench": self._ros.publisher(WrenchStamped, config.topic("wrench"),
                                            self._qos("wrench")),
            "tactile_left": self._ros.publisher(Image, config.topic("tactile_left"),
                                                  self._qos("tactile")),
            "tactile_right": self._ros.publisher(Image, config.topic("tactile_right"),
                                                   self._qos("tactile")),
            "state": self._ros.publisher(String, config.sim("state"), reliable),
        }
        if config.topic("mocap"):
            self._pub["mocap"] = self._ros.publisher(PoseStamped, config.topic("mocap"),
                                                       self._qos("mocap"))
        self._subs = [self._ros.subscription(String, config.sim("step"), self._on_step,
                                               reliable)]
        for part in self._controllers:
            self._subs.append(self._ros.subscription(
                JointTrajectory, config.controller_topic(part),
                lambda message, part=part: self._on_trajectory(part, message), reliable))

    def _on_step(self, message: Any) -> None:
        self._requests.put(json.loads(message.data))

    def _on_trajectory(self, part: str, message: Any) -> None:
        with self._lock:
            self._controllers[part].received.append((message, wall.monotonic()))
            self._lock.notify_all()

    # ------------------------------------------------------------------ serving
    def serve(self, *, ready: Any = None) -> None:
        """Serve step requests until KeyboardInterrupt (SIGINT/SIGTERM)."""
        self.note(f"serving on ROS_DOMAIN_ID={_domain()} ({self.config.source})")
        if ready is not None:
            ready()
        while True:
            try:
                request = self._requests.get(timeout=IDLE_REPUBLISH)
            except queue.Empty:
                self._publish_all()
                continue
            if self.fault == "pause" and self.fault_active:
                self._refuse(request)  # answers no more: the client must notice by itself
                continue
            if int(request.get("seq", 0)) <= self._served:
                self._publish_all()  # a repeated request: its answer again
                continue
            self._served = int(request.get("seq", 0))
            self.step(request)

    def _refuse(self, request: dict[str, Any]) -> None:
        """Say once that the pause has begun: a new step is asked for and not answered. The
        client asks for it only after taking in every sample of the last answered one, so from
        this line on nothing of the run is still on its way."""
        seq = int(request.get("seq", 0))
        if seq > self._served and not self._refused:
            self._refused = True
            self.note(f"fault pause: step {seq} not answered")

    def step(self, request: dict[str, Any]) -> None:
        # The process's CPU time (every thread) at each served step, for ``bench ros2``.
        self.cpu_steps.append(wall.process_time())
        self._apply_commands(request.get("sent", {}))
        for spec in request.get("handovers", []):
            self._start_handover(spec)
        duration = float(request.get("duration", 0.0))
        if duration > 0:
            self.world.advance(duration)
        self._update_fault()
        self._publish_all(seq=int(request.get("seq", 0)))

    def _apply_commands(self, sent: dict[str, int]) -> None:
        deadline = wall.monotonic() + COMMAND_WAIT
        with self._lock:
            while any(len(self._controllers[p].received) < int(n) for p, n in sent.items()
                      if p in self._controllers) and wall.monotonic() < deadline:
                self._lock.wait(timeout=0.05)
            late = {p: (len(self._controllers[p].received), int(n)) for p, n in sent.items()
                    if p in self._controllers and len(self._controllers[p].received) < int(n)}
            if late:
                self.note(f"trajectory messages missing after {COMMAND_WAIT:g} s: {late}")
            for part, controller in self._controllers.items():
                upto = min(int(sent.get(part, 0)), len(controller.received))
                for message, arrived in controller.received[controller.applied:upto]:
                    self._note_stop(part, message, arrived)
                    self._command(part, message)
                controller.applied = max(controller.applied, upto)

    def _note_stop(self, part: str, message: Any, arrived: float) -> None:
        """The first torso hold of the descent (a set-point equal to the torso position last
        published): how long after those samples left it arrived, for ``bench ros2``."""
        if (part != "torso" or not self.descending or self.stop is not None
                or not message.points or self._published_torso is None):
            return
        if message.points[-1].positions[0] == self._published_torso:
            self.stop = {"sim_time_s": round(self.world.time(), 3),
                         "latency_ms": (arrived - self._published_at) * 1000.0}

    def _command(self, part: str, message: Any) -> None:
        if not message.points:
            return
        if part == "torso" and self.fault == "torso-stuck" and self.fault_active:
            return  # the stuck controller takes the message and does nothing
        point = message.points[-1]
        by_name = dict(zip(message.joint_names, point.positions, strict=False))
        joints = self._controllers[part].joints
        if any(name not in by_name for name in joints):
            self.note(f"ignored a {part} trajectory naming {list(message.joint_names)}")
            return
        values = np.array([by_name[name] for name in joints], dtype=float)
        if part == "arm":
            self.world.command_arm(values)
        elif part == "torso":
            self.world.command_torso(float(values[0]))
        else:
            force = float(point.effort[0]) if len(point.effort) else None
            self.world.command_gripper(float(np.mean(values)), force=force)

    def _start_handover(self, spec: dict[str, Any]) -> None:
        from sim_world.world import HandoverError, HandoverSpec

        self._handovers += 1
        self._handover_error = ""
        try:
            self.world.start_handover(HandoverSpec(**spec))
        except (HandoverError, TypeError) as error:
            self._handover_error = str(error)
        self._handover_torso = None
        self.descending = False

    def _update_fault(self) -> None:
        world = self.world
        if self._handover_torso is None and world.handover_state == "held":
            self._handover_torso = world.torso_position()
            self.note(f"handover held at {world.time():.2f} s")
            if self.fault == "torso-stuck":  # it cannot wait for a descent it prevents
                self._activate_fault()
        if (not self.descending and self._handover_torso is not None
                and world.torso_position() < self._handover_torso - DESCENT_DROP):
            self.descending = True
            self.note(f"descent under way at {world.time():.2f} s")
            if self.fault not in ("none", "torso-stuck"):
                self._activate_fault()

    def _activate_fault(self) -> None:
        self.fault_active = True
        self.note(f"fault {self.fault} from {self.world.time():.2f} s")

    # ------------------------------------------------------------------ publishing
    def _publish_all(self, *, seq: int | None = None) -> None:
        if seq is not None or not self._last:
            self._last = self._messages(seq=seq if seq is not None else 0)
            self._published_torso = self.world.torso_position()
            self._published_at = wall.monotonic()
        silent = {"tactile_left", "tactile_right"} if (
            self.fault == "tactile-stops" and self.fault_active) else set()
        for role in ("joint_states", "wrench", "tactile_left", "tactile_right", "mocap",
                     "state", "clock"):
            if role in self._last and role in self._pub and role not in silent:
                self._pub[role].publish(self._last[role])

    def _messages(self, *, seq: int) -> dict[str, Any]:
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String

        world, frames = self.world, self.config.values["frames"]
        now = world.time()
        names = self.config.joints("arm") + [self.config.joints("torso")] + \
            self.config.joints("gripper")
        states = world.joint_states()
        model = [*ARM_JOINTS, TORSO_JOINT, *FINGER_JOINTS]
        positions = {name: states[m] for name, m in zip(names, model, strict=True)}
        # What an untared sensor reads: the world's own tare undone, the sensor's bias added.
        wrench = world.wrench() + world.wrench_tare + self.wrench_bias
        if self.fault == "ft-nan" and self.fault_active:
            wrench = np.full(6, np.nan)
        frame = world.tactile()
        out = {
            "joint_states": messages.joint_state(positions=positions, stamp=now),
            "wrench": messages.wrench_message(wrench=wrench, stamp=frame.stamp,
                                              frame_id=frames["wrench"]),
            "tactile_left": messages.pad_image(raw=frame.raw[0], stamp=frame.stamp,
                                               frame_id=frames["tactile_left"]),
            "tactile_right": messages.pad_image(raw=frame.raw[1], stamp=frame.stamp,
                                                frame_id=frames["tactile_right"]),
            "state": String(data=json.dumps(self.state(seq=seq))),
            "clock": Clock(clock=messages.to_stamp(now)),
        }
        if world.object_id is not None:
            pose = world.object_pose()
            placing = pose.rotation @ world.object_spec.R_object_placing
            out["mocap"] = messages.pose_message(position=pose.position, rotation=placing,
                                                 stamp=now, frame_id=frames["world"])
        return out

    def state(self, *, seq: int) -> dict[str, Any]:
        """The ground truth the sim-only nodes need (docs/ROS2.md)."""
        world = self.world
        held = world.object_id is not None
        error = getattr(self, "_handover_error", "")
        return {
            "seq": seq, "time": world.time(), "handovers": self._handovers,
            "handover_state": "dropped" if error else world.handover_state,
            "handover_failure": error or world.handover_failure,
            "sensor": world.sensor,
            "object": world.object_spec.name if held and world.object_spec else None,
            "placing_normal_world": (world.true_placing_normal_world().tolist() if held
                                     else None),
            "release_height": world.release_height,
            "table_contact": world.object_table_contact(),
            "gripper_contact": world.object_gripper_contact(),
        }

    # ------------------------------------------------------------------ shutting down
    def settle_report(self, *, settle: float) -> dict[str, Any]:
        """Simulate ``settle`` s under the last commands; what the robot did meanwhile."""
        with self._lock:
            sent = {part: len(c.received) for part, c in self._controllers.items()}
        self._apply_commands(sent)
        torso, opening = self.world.torso_position(), self.world.finger_opening()
        self.world.advance(settle)
        return {"time": self.world.time(), "fault": self.fault,
                "fault_active": self.fault_active, "settle_s": settle,
                "torso_travel_m": abs(self.world.torso_position() - torso),
                "finger_travel_m": abs(self.world.finger_opening() - opening),
                "object_held": self.world.object_gripper_contact(),
                "handover_state": self.world.handover_state, "stop": self.stop,
                "steps": len(self.cpu_steps), "cpu_ms_per_step": self._cpu_ms_per_step(),
                "events": self.events}

    def _cpu_ms_per_step(self) -> float | None:
        """CPU time of this process from the first served step to the last, per step."""
        if len(self.cpu_steps) < 2:
            return None
        return (self.cpu_steps[-1] - self.cpu_steps[0]) / (len(self.cpu_steps) - 1) * 1000.0

    def note(self, event: str) -> None:
        self.events.append(event)
        print(f"serve-ros2: {event}", flush=True)

    def close(self) -> None:
        self._ros.shutdown()
        self.world.close()


def _domain() -> str:
    import os

    return os.environ.get("ROS_DOMAIN_ID", "0")


def _wrench_bias(text: str) -> tuple[float, ...]:
    """--wrench-bias: six finite numbers separated by commas."""
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 6 or not all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not six finite numbers FX,FY,FZ,TX,TY,TZ (N, N m), e.g. 0,0,1.5,0,0,0")
    return values


def add_subcommand(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("serve-ros2", help="serve the simulated TIAGo over ROS 2 "
                                               "(docs/ROS2.md)")
    parser.add_argument("--robot-config", type=Path, metavar="FILE",
                        help="topic, controller, joint and frame names (default: TIAGo's)")
    parser.add_argument("--seed", type=int, default=0, help="the world's seed (as --seed)")
    parser.add_argument("--fault", choices=FAULTS, default="none",
                        help="misbehave once the descent has begun (docs/ROS2.md)")
    parser.add_argument("--wrench-bias", type=_wrench_bias, default=(0.0,) * 6,
                        metavar="FX,FY,FZ,TX,TY,TZ",
                        help="N and N m the F/T reads at rest (it publishes untared readings; "
                             "the ros2 backend tares them), default 0")
    parser.add_argument("--report", type=Path, metavar="FILE",
                        help="on SIGTERM/SIGINT: simulate --settle s more, write this JSON")
    parser.add_argument("--settle", type=float, default=0.5, help="s, for --report")
    parser.set_defaults(func=run_server)


def run_server(args: argparse.Namespace) -> int:
    try:
        config = load_config(args.robot_config)
        if not config.lockstep:
            raise BadInput(f"--robot-config {config.source}: serve-ros2 needs [sim] enabled")
        if args.settle < 0 or args.settle > 60:
            raise BadInput(f"--settle must be in [0, 60] s, got {args.settle}")
        server = SimServer(config=config, seed=args.seed, fault=args.fault,
                           wrench_bias=args.wrench_bias)
    except BadInput as error:
        print(f"placing-bt: {error}", file=sys.stderr)
        return 2
    try:
        server.serve()
    except KeyboardInterrupt:
        pass
    with interrupts.deferred():
        if args.report:
            report = server.settle_report(settle=args.settle)
            write_atomically(args.report, json.dumps(report, indent=2) + "\n")
        server.close()
    return 0
