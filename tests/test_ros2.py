"""The ros2 backend end to end: ``placing-bt serve-ros2`` in its own process, ``placing-bt run
--robot ros2`` in another, real rclpy and Fast DDS between them (docs/ROS2.md).

Every server gets its own ROS_DOMAIN_ID (held by a lock file while it runs) and localhost
discovery, and is ended by its process id. Waits are for states (a line the server prints, a
process that exits), each bounded so that a hang fails loudly.
"""

from __future__ import annotations

import fcntl
import importlib.util
import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest

from py_trees_btcpp.diagnostics import BadInput

if importlib.util.find_spec("rclpy") is None:
    pytest.skip("rclpy is missing: install the ros2 extra with pip install '.[ros2]'",
                allow_module_level=True)

REPO = Path(__file__).resolve().parents[1]
TREE = REPO / "trees" / "place_cylinder.xml"
ARGS = ["--set", "method=placenet-tactile", "--quiet"]
RUN_TIMEOUT = 600  # s wall: a client that has not ended by then hangs
# ROS 2 against in-process, same trial: measured 1.4e-7 rad (estimate) and 1.1e-5 rad (final
# tilt) apart; the tolerances leave room for the forward kinematics' rounding to shift a tick.
ESTIMATE_TOLERANCE = 1e-4  # rad
TILT_TOLERANCE = 5e-3  # rad
STOPPED = 1e-3  # m the torso may travel in the half second after a fault


@contextmanager
def held_domain() -> Iterator[int]:
    """A ROS_DOMAIN_ID no other test process holds (a lock file per id, freed on exit)."""
    for candidate in range(20, 100):
        handle = open(f"/tmp/placing_bt_ros_domain_{candidate}.lock", "w")  # noqa: SIM115
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        try:
            yield candidate
        finally:
            handle.close()
        return
    pytest.fail("no free ROS_DOMAIN_ID in 20..99")


@pytest.fixture
def domain() -> Iterator[int]:
    with held_domain() as candidate:
        yield candidate


def ros_env(domain: int) -> dict[str, str]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               OMP_NUM_THREADS="1", PYTHONPATH=str(REPO))
    env.pop("ROS_STATIC_PEERS", None)
    return env


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "placing_bt.commands.cli", *args]


class Server:
    """``placing-bt serve-ros2`` in its own process; its printed lines are collected."""

    def __init__(self, *, domain: int, tmp: Path, fault: str = "none",
                 extra: tuple[str, ...] = ()) -> None:
        self.report = tmp / f"server-{fault}.json"
        self.process = subprocess.Popen(
            cli("serve-ros2", "--fault", fault, "--report", str(self.report), *extra),
            env=ros_env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: queue.Queue[str] = queue.Queue()
        self.output: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        self.wait_for("serving on")

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.put(line)

    def wait_for(self, text: str, *, timeout: float = 120.0) -> str:
        """The first printed line containing ``text``; fails if the server ends first."""
        while True:
            try:
                line = self.lines.get(timeout=timeout)
            except queue.Empty:
                pytest.fail(f"serve-ros2 printed no {text!r} within {timeout} s: "
                            f"{''.join(self.output)}")
            self.output.append(line)
            if text in line:
                return line

    def stop(self) -> dict:
        """SIGTERM by pid, wait for the exit; the report of what the robot did then."""
        self.process.send_signal(signal.SIGTERM)
        assert self.process.wait(timeout=120) == 0, "".join(self.output)
        return json.loads(self.report.read_text())

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=60)


@pytest.fixture
def serve(domain: int, tmp_path: Path) -> Iterator[object]:
    servers: list[Server] = []

    def start(fault: str = "none", *extra: str) -> Server:
        servers.append(Server(domain=domain, tmp=tmp_path, fault=fault, extra=extra))
        return servers[-1]

    yield start
    for server in servers:
        server.kill()


@dataclass
class Client:
    returncode: int
    stderr: str
    result: dict


def run_client(domain: int, tmp: Path, *extra: str, name: str = "r") -> Client:
    json_path = tmp / f"{name}.json"
    proc = subprocess.run(cli("run", str(TREE), "--robot", "ros2", *ARGS, "--json",
                              str(json_path), *extra),
                          env=ros_env(domain), capture_output=True, text=True,
                          timeout=RUN_TIMEOUT, check=False)
    result = json.loads(json_path.read_text()) if json_path.exists() else {}
    return Client(returncode=proc.returncode, stderr=proc.stderr, result=result)


# ---------------------------------------------------------------------- the trial over ROS 2
@dataclass
class RosTrial:
    client: Client
    report: dict
    recording: Path


@pytest.fixture(scope="module")
def ros_trial(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RosTrial]:
    tmp = tmp_path_factory.mktemp("ros2")
    with held_domain() as candidate:
        server = Server(domain=candidate, tmp=tmp)
        try:
            recording = tmp / "r.rrd"
            client = run_client(candidate, tmp, "--record", str(recording))
            report = server.stop()
        finally:
            server.kill()
    yield RosTrial(client=client, report=report, recording=recording)


def test_place_cylinder_succeeds_over_ros2_and_is_recorded(ros_trial: RosTrial) -> None:
    from rerun.chunk import RrdReader

    from placing_bt.rerun_files import verify_recording

    client = ros_trial.client
    assert client.returncode == 0, client.stderr
    assert client.result["status"] == "SUCCESS", client.result["failure_reason"]
    assert "Traceback" not in client.stderr
    verify_recording(ros_trial.recording)
    entities = {chunk.entity_path.lstrip("/") for chunk in RrdReader(ros_trial.recording).stream()}
    robot = {"tf/torso_lift_joint", "tf/arm_7_joint", "tf/gripper_left_finger_joint"}
    pads = {"tactile/left", "tactile/right", "tactile/merged"}
    tree = {"tree/log", "tree/state", "result"}
    assert robot | pads | tree <= entities, sorted((robot | pads | tree) - entities)
    assert any(e.startswith("world/tiago/visual_geometries/") for e in entities)
    # The server's own ground truth: placed, released, nothing held any more.
    assert ros_trial.report["handover_state"] == "held"
    assert ros_trial.report["object_held"] is False


def test_same_trial_in_process_reaches_the_same_outcome(ros_trial: RosTrial) -> None:
    from placing_bt.commands.trial import TrialSpec, run_trial

    local = run_trial(TrialSpec(tree=TREE, ports={"method": "placenet-tactile"})).result
    remote = ros_trial.client.result
    assert remote["status"] == local.status == "SUCCESS"
    assert abs(remote["angular_error_rad"] - local.angular_error_rad) <= ESTIMATE_TOLERANCE
    assert abs(remote["final_tilt_rad"] - local.final_tilt_rad) <= TILT_TOLERANCE
    contact = "/place/contact_time"
    assert abs(remote["blackboard"][contact] - local.blackboard[contact]) <= 0.025


# ---------------------------------------------------------------------- faults over ROS 2
@pytest.mark.parametrize(("fault", "reason"), [
    ("tactile-stops", "stale"),
    ("ft-nan", "/wrist_ft published NaN/inf"),
    ("torso-stuck", "torso_controller does not move"),
])
def test_fault_ends_in_a_clean_failure_torso_stopped_grip_kept(
        fault: str, reason: str, serve: object, domain: int, tmp_path: Path) -> None:
    server = serve(fault)
    client = run_client(domain, tmp_path)
    report = server.stop()
    assert client.returncode == 1, client.stderr
    assert client.result["status"] == "FAILURE"
    assert reason in client.result["failure_reason"], client.result["failure_reason"]
    assert "Traceback" not in client.stderr
    assert "open_gripper" not in json.dumps(client.result["phase_durations"])
    assert "release" not in client.result["phase_durations"]  # never a placement
    assert report["fault_active"] is True
    assert report["torso_travel_m"] < STOPPED, report
    assert report["object_held"] is True, report


def test_server_killed_mid_descent_ends_in_a_clean_failure(serve: object, domain: int,
                                                           tmp_path: Path) -> None:
    server = serve("pause")
    outcome: dict[str, Client] = {}
    thread = threading.Thread(target=lambda: outcome.update(c=run_client(domain, tmp_path)))
    thread.start()
    # Mid-descent, once the client asks for a step the pause leaves unanswered: killed any
    # earlier, the server could die half-way through publishing its last answer.
    server.wait_for("not answered")
    os.kill(server.process.pid, signal.SIGKILL)
    server.process.wait(timeout=60)
    thread.join(timeout=RUN_TIMEOUT)
    assert not thread.is_alive(), "the client hangs after the server was killed"
    client = outcome["c"]
    assert client.returncode == 1, client.stderr
    assert client.result["status"] == "FAILURE"
    assert "lost the robot" in client.result["failure_reason"]
    assert "descend_until_contact" in client.result["failure_reason"]
    assert "Traceback" not in client.stderr


# ---------------------------------------------------------------------- the wrench's tare
WRENCH_BIAS = (1.5, -2.0, 3.0, 0.1, 0.2, -0.3)  # N, N m: what the served F/T reads at rest


def test_backend_tares_the_wrench_as_the_simulated_world(
        serve: object, domain: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """The server publishes untared readings with a bias; the backend in this process reads
    zero at rest, tares again 0.03 s into the handover, and from then on reads what the
    in-process world reads, tick by tick, through the closing and with the object held."""
    import numpy as np

    from placing_ros2.config import load_config
    from placing_ros2.remote_world import RemoteWorld
    from placing_ros2.robot import Ros2Robot
    from sim_world.handover import HandoverProcess, HandoverSpec
    from sim_world.world import SimWorld

    serve("none", "--wrench-bias", ",".join(str(v) for v in WRENCH_BIAS))
    for name, value in ros_env(domain).items():
        monkeypatch.setenv(name, value)
    robot = Ros2Robot(config=load_config(None))
    local = SimWorld(seed=0)
    try:
        assert robot.wrench_tare is not None  # the first reading, at rest: the bias
        assert np.allclose(robot.wrench_tare.value, WRENCH_BIAS, atol=1e-9), robot.wrench_tare
        assert np.allclose(robot.wrench(), 0.0, atol=1e-9), robot.wrench()
        spec = HandoverSpec(object="cylinder")
        start = robot.time()
        assert start == local.time()
        RemoteWorld(robot).start_handover(spec)
        local.start_handover(spec)
        loads = []
        for _ in range(100):  # 1 s: closing (0.35 s), settling (0.4 s), then held
            robot.advance(0.01)
            local.advance(0.01)
            assert robot.time() == pytest.approx(local.time(), abs=1e-9)
            assert np.allclose(robot.wrench(), local.wrench(), atol=1e-9), \
                (robot.time(), robot.wrench(), local.wrench())
            loads.append(float(np.linalg.norm(local.wrench()[:3])))
        assert robot.wrench_tare is not None
        assert robot.wrench_tare.stamp == pytest.approx(start + HandoverProcess.TARE_TIME,
                                                        abs=1e-9)
        assert robot.sim_state["handover_state"] == local.handover_state == "held"
        assert max(loads) > 0.1  # the object's weight and the squeeze did reach the F/T
    finally:
        robot.shutdown()
        local.close()


def test_wrench_bias_must_be_six_numbers(domain: int) -> None:
    proc = subprocess.run(cli("serve-ros2", "--wrench-bias", "1,2,x"), env=ros_env(domain),
                          capture_output=True, text=True, timeout=RUN_TIMEOUT, check=False)
    assert proc.returncode == 2
    assert "--wrench-bias" in proc.stderr and "not six finite numbers" in proc.stderr


# ---------------------------------------------------------------------- start-up and config
def test_no_robot_exits_2_naming_the_topic(domain: int, tmp_path: Path) -> None:
    config = tmp_path / "quick.toml"
    config.write_text("[node]\nstartup_timeout = 1.0\n")
    proc = subprocess.run(cli("run", str(TREE), "--robot", "ros2", "--robot-config",
                              str(config), *ARGS), env=ros_env(domain), capture_output=True,
                          text=True, timeout=RUN_TIMEOUT, check=False)
    assert proc.returncode == 2, proc.stderr
    assert "no message on /clock, /joint_states, /wrist_ft, /tactile/left" in proc.stderr


def test_bad_robot_config_exits_2_before_connecting(domain: int, tmp_path: Path) -> None:
    config = tmp_path / "bad.toml"
    config.write_text('[topics]\nwrench = "/ft"\ntactile = "/pads"\n')
    proc = subprocess.run(cli("run", str(TREE), "--robot", "ros2", "--robot-config",
                              str(config), *ARGS), env=ros_env(domain), capture_output=True,
                          text=True, timeout=RUN_TIMEOUT, check=False)
    assert proc.returncode == 2
    assert "unknown key topics.tactile" in proc.stderr and "tactile_left" in proc.stderr
    sim = subprocess.run(cli("run", str(TREE), "--robot-config", str(config), *ARGS),
                         env=ros_env(domain), capture_output=True, text=True,
                         timeout=RUN_TIMEOUT, check=False)
    assert sim.returncode == 2 and "backend 'sim' takes no configuration file" in sim.stderr


def test_config_overrides_keep_the_defaults_and_check_types(tmp_path: Path) -> None:
    from placing_ros2.config import load_config

    path = tmp_path / "c.toml"
    path.write_text('[controllers]\ntorso = "my_torso"\n[qos]\ntactile = { depth = 1 }\n')
    config = load_config(path)
    assert config.controller_topic("torso") == "/my_torso/joint_trajectory"
    assert config.controller_topic("arm") == "/arm_controller/joint_trajectory"
    assert config.qos("tactile").depth == 1
    assert config.qos("tactile").reliability == "best_effort"
    path.write_text('[qos]\nwrench = { reliability = "sometimes" }\n')
    with pytest.raises(BadInput, match="qos.wrench.reliability must be one of reliable"):
        load_config(path)
    path.write_text('[node]\nstale_after = "soon"\n')
    with pytest.raises(BadInput, match="node.stale_after must be a float"):
        load_config(path)


def test_pad_image_round_trip_is_exact() -> None:
    import numpy as np

    from placing_ros2 import messages
    from placing_ros2.ros import import_rclpy

    import_rclpy()
    raw = np.random.default_rng(0).integers(0, 4096, size=(16, 16)).astype(np.uint16)
    image = messages.pad_image(raw=raw, stamp=1.25, frame_id="gripper_left_pad_link")
    assert (image.encoding, image.height, image.width, image.step) == ("mono16", 16, 16, 32)
    assert np.array_equal(messages.pad_raw(image), raw)
    assert messages.stamp_seconds(image.header.stamp) == 1.25
    pressure = messages.pressure_from_raw(raw)
    assert np.array_equal(pressure, 1.0 - raw.astype(np.float32) / np.float32(4095))
    image.encoding = "rgb8"
    with pytest.raises(messages.BadMessage, match="expected 16x16 'mono16'"):
        messages.pad_raw(image)


def test_pose_quaternion_round_trip_is_exact_on_every_branch() -> None:
    """The closed-form conversions, on random rotations and the half turns about each axis
    (each picks another branch of the matrix-to-quaternion formula)."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    from placing_ros2 import messages

    half_turns = Rotation.from_rotvec(np.pi * np.eye(3)).as_matrix()
    rotations = np.concatenate([Rotation.random(200, random_state=3).as_matrix(), half_turns,
                                np.eye(3)[None]])
    for R in rotations:
        x, y, z, w = messages.quaternion_from_matrix(R)
        assert w >= 0 and abs(x * x + y * y + z * z + w * w - 1) < 1e-12
        assert np.allclose(messages.matrix_from_quaternion(x, y, z, w), R, atol=1e-12)
        assert np.allclose(Rotation.from_quat([x, y, z, w]).as_matrix(), R, atol=1e-12)
    with pytest.raises(messages.BadMessage, match="not a unit quaternion"):
        messages.matrix_from_quaternion(0.0, 0.0, 0.0, 2.0)


def test_nodes_over_ros2_include_the_sim_only_ones() -> None:
    proc = subprocess.run(cli("nodes", "--robot", "ros2"), env=ros_env(0), capture_output=True,
                          text=True, timeout=RUN_TIMEOUT, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "SimHandover" in proc.stdout and "CheckPlacement" in proc.stdout


def test_bench_ros2_measures_both_in_one_run(domain: int) -> None:
    proc = subprocess.run(cli("bench", "ros2"), env=ros_env(domain), capture_output=True,
                          text=True, timeout=RUN_TIMEOUT, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = {line.split()[0]: line.split() for line in proc.stdout.splitlines()
            if line.startswith(("in-process ", "ros2 "))}
    assert set(rows) == {"in-process", "ros2"}, proc.stdout
    for name, (_, status, ticks, seconds, rate, stop_ms, cpu_ms) in rows.items():
        assert status == "SUCCESS", name
        assert int(ticks) > 500 and float(seconds) > 0
        # ticks per wall second, against the printed seconds (rounded to 0.01 s) and rate (0.1)
        low, high = (int(ticks) / (float(seconds) + 0.005) - 0.05,
                     int(ticks) / max(float(seconds) - 0.005, 1e-9) + 0.05)
        assert low <= float(rate) <= high, (name, rate, low, high)
        assert float(stop_ms) > 0, f"{name}: no torso stop measured"
        assert float(cpu_ms) > 0, f"{name}: no CPU time measured"
    parts = re.search(r"the executive ([0-9.]+) ms \+ serve-ros2 ([0-9.]+) ms", proc.stdout)
    assert parts is not None, proc.stdout
    assert float(parts[1]) + float(parts[2]) == pytest.approx(float(rows["ros2"][6]), abs=0.02)
    assert "added stop latency over ROS 2:" in proc.stdout


def test_a_server_serves_one_client_after_another(serve: object, domain: int,
                                                  tmp_path: Path) -> None:
    """Two clients in turn, the second without motion capture: its estimate has no error."""
    serve()
    no_mocap = tmp_path / "no_mocap.toml"
    no_mocap.write_text('[topics]\nmocap = ""\n')
    errors = {}
    for name, extra in (("first", ()), ("second", ("--robot-config", str(no_mocap)))):
        client = run_client(domain, tmp_path, "--max-sim-time", "1.0", *extra, name=name)
        assert client.returncode == 1, client.stderr
        assert "sim-time limit" in client.result["failure_reason"], client.result
        assert client.result["sim_time_s"] == pytest.approx(1.0, abs=0.011), name
        assert client.result["blackboard"]["/place/estimate_valid"] is True, name
        errors[name] = client.result["angular_error_rad"]
    assert errors["first"] is not None and 0 <= errors["first"] < 0.1
    assert errors["second"] is None
