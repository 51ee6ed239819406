"""Robot backends: how a trial connects, with the physics its tree asks for."""

from __future__ import annotations

from pathlib import Path

import pytest

from placing_bt import backends
from placing_bt.backends import Connection
from placing_bt.commands.trial import TrialSpec, run_trial
from sim_world import world as world_module
from sim_world.backend import BACKEND as SIM


class _Recorder:
    """A backend that records what it was connected with (no robot of its own)."""

    name = "recording"
    summary = "records its connect calls (tests)"

    def __init__(self) -> None:
        self.calls: list[dict] = []

    def register_nodes(self) -> None:
        """None."""

    def injections(self) -> tuple:
        return ()


class _WithPhysics(_Recorder):
    def connect(self, *, seed: int, physics: str | None = None) -> Connection:
        self.calls.append({"seed": seed, "physics": physics})
        return Connection(robot=None)  # type: ignore[arg-type]


class _WithoutPhysics(_Recorder):
    def connect(self, *, seed: int) -> Connection:  # written before the keyword existed
        self.calls.append({"seed": seed})
        return Connection(robot=None)  # type: ignore[arg-type]


def test_connect_passes_the_physics_only_to_a_backend_that_takes_it() -> None:
    taking, older = _WithPhysics(), _WithoutPhysics()
    backends.connect(taking, seed=3, physics="kinematic-arm")
    backends.connect(taking, seed=4)
    backends.connect(older, seed=5, physics="kinematic-arm")
    assert taking.calls == [{"seed": 3, "physics": "kinematic-arm"},
                            {"seed": 4, "physics": None}]
    assert older.calls == [{"seed": 5}]


@pytest.mark.parametrize(("asked", "built"), [("kinematic-arm", "kinematic-arm"),
                                              (None, "reference"),
                                              ("no-such-physics", "reference")])
def test_the_simulator_builds_its_world_with_the_physics_asked_for(asked: str | None,
                                                                  built: str) -> None:
    connection = SIM.connect(seed=0, physics=asked)
    try:
        assert connection.scene.physics == built
    finally:
        connection.close()


def test_a_trial_asking_for_other_physics_builds_its_world_once(
        monkeypatch: pytest.MonkeyPatch) -> None:
    builds: list[str] = []
    real = world_module.SimWorld._build

    def counted(self: world_module.SimWorld) -> None:
        builds.append(self.physics_settings.name)
        real(self)

    monkeypatch.setattr(world_module.SimWorld, "_build", counted)
    tree = Path(__file__).parents[1] / "trees" / "place_object.xml"
    result = run_trial(TrialSpec(tree=tree, ports={"physics": "kinematic-arm",
                                                   "method": "oracle"})).result
    assert result.physics == "kinematic-arm" and result.status == "SUCCESS"
    assert builds == ["kinematic-arm"]
