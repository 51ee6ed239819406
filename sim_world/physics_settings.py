"""Named physics settings of the simulated world: ``reference`` (the default), ``fast`` and
``kinematic-arm``.

- ``reference``: the full TIAGo URDF, up to 100 solver iterations with Bullet's default
  residual threshold (1e-7), Bullet's friction cone. Every published table was measured with
  it; its frames are bitwise those of the world before ``fast`` existed.
- ``fast``: the merged TIAGo (``tiago.robot_urdf(physics=True)``, sim_world/urdf_merge.py), the
  solver stopping at a residual of 1e-6, two-direction pyramid friction. Faster
  (docs/SIMULATION.md, "Physics settings and their speed"); opt-in, as two household grasps
  slip on it.
- ``kinematic-arm``: the torso and the arm follow their position controllers kinematically and
  only the hand is a Bullet body (sim_world/arm.py), the solver stopping at a residual of 1e-6,
  Bullet's friction cone. Faster than ``fast`` and passing every check ``fast`` fails
  (docs/SIMULATION.md); opt-in.

Settings are chosen per run the way the sensor profile is: the ``physics`` port of
``SimHandover`` (the place trees declare it as a root port, so ``placing-bt run ... --set
physics=fast``), ``WorldConfig.physics``, ``placing-bt evaluate|collect|calibrate --physics``.
"""

from __future__ import annotations

from dataclasses import dataclass

DEFAULT_PHYSICS = "reference"
BASELINE_PHYSICS = "reference"  # what the other settings are measured against (bench)


@dataclass(frozen=True)
class PhysicsSettings:
    """What Bullet simulates and how its solver runs."""

    name: str
    merged_model: bool  # True: the merged TIAGo; False: the full URDF
    solver_iterations: int
    # The solver stops before solver_iterations once an iteration changes the impulses by less
    # than this (squared, summed); 1e-4 and 1e-5 made a mesh box's ray-cast image drift 17-35%
    # from the analytic box's (docs/SIMULATION.md).
    solver_residual_threshold: float
    cone_friction: bool  # Bullet's friction cone; False: the two-direction pyramid
    # True: the torso and arm follow their controllers kinematically and only the hand is a
    # Bullet body (sim_world/arm.py, KinematicArm), its fixed links merged as merged_model's.
    kinematic_arm: bool = False


PHYSICS: dict[str, PhysicsSettings] = {
    "reference": PhysicsSettings(name="reference", merged_model=False, solver_iterations=100,
                                 solver_residual_threshold=1e-7, cone_friction=True),
    "fast": PhysicsSettings(name="fast", merged_model=True, solver_iterations=100,
                            solver_residual_threshold=1e-6, cone_friction=False),
    "kinematic-arm": PhysicsSettings(name="kinematic-arm", merged_model=True,
                                     solver_iterations=100, solver_residual_threshold=1e-6,
                                     cone_friction=True, kinematic_arm=True),
}


class UnknownPhysics(ValueError):
    """A physics settings name that is not defined."""


def physics_problem(name: str) -> str | None:
    """Why ``name`` is not a physics settings name (listing the allowed ones), or None."""
    if name in PHYSICS:
        return None
    return f"unknown physics '{name}'; allowed: {', '.join(PHYSICS)}"


def physics_settings(name: str) -> PhysicsSettings:
    """The settings called ``name``; UnknownPhysics lists the allowed ones."""
    problem = physics_problem(name)
    if problem is not None:
        raise UnknownPhysics(problem)
    return PHYSICS[name]
