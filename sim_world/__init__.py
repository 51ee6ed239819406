"""The simulated TIAGo: a PyBullet world that is a ``placing_bt.robot.Robot``.

``physics_client`` is imported first: it imports PyBullet without PyBullet's banner.
"""

from sim_world import physics_client  # noqa: F401 - before any module imports pybullet
