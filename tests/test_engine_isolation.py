"""The engine, py_trees_btcpp, on its own: with the placing skill, the simulator, torch, placo,
PyBullet and Rerun unimportable, it imports, loads and ticks every tree under tests/ that uses
only BT.CPP's built-in nodes, and passes the BT.CPP conformance tests.

Each check runs in a fresh interpreter whose import system refuses the blocked packages (a
``sys.meta_path`` finder placed first), so an import of any of them, at any depth, fails there.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLOCKED = ("placing_bt", "sim_world", "placing_ros2", "torch", "placo", "pybullet",
           "pybullet_data", "rerun", "example_robot_data")
CONFORMANCE = ("tests/test_btcpp_conformance.py", "tests/test_btcpp_script_conformance.py")

_BLOCKER = textwrap.dedent(f"""
    import importlib.abc, sys

    class Blocker(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in {set(BLOCKED)!r}:
                raise ModuleNotFoundError(f"{{name}} is blocked in this test", name=name)
            return None

    sys.meta_path.insert(0, Blocker())
""")

_LOAD_AND_TICK = textwrap.dedent("""
    import importlib, json, pkgutil
    from pathlib import Path

    import py_trees
    from lxml import etree
    from py_trees.common import Status

    import py_trees_btcpp
    from py_trees_btcpp import blackboard, load_tree, tick_once
    from py_trees_btcpp.nodes.control import BTCPP_BUILTINS

    modules = [info.name for info in pkgutil.walk_packages(py_trees_btcpp.__path__,
                                                           "py_trees_btcpp.")]
    for name in modules:
        importlib.import_module(name)

    class Clock:
        now = 0.0

        def time(self):
            return self.now

    def node_tags(path):
        # The node tags of the trees of path and of every file it includes.
        root = etree.parse(str(path)).getroot()
        tags = {element.tag for tree in root.iter("BehaviorTree") for element in tree.iter()
                if isinstance(element.tag, str)} - {"BehaviorTree"}
        for include in root.iter("include"):
            tags |= node_tags(path.parent / include.get("path"))
        return tags

    def built_in_only(path):
        has_tree = etree.parse(str(path)).getroot().find("BehaviorTree") is not None
        return has_tree and node_tags(path) <= set(BTCPP_BUILTINS)

    ran = {}
    for path in sorted(Path("tests").rglob("*.xml")):
        if "lib" in path.parts or not built_in_only(path):  # lib/: included, not run
            continue
        blackboard.reset()
        tree = load_tree(path, palette={})
        clock = Clock()
        py_trees.trees.BehaviourTree(tree.root).setup(robot=clock)
        for _ in range(1000):
            tick_once(tree.root)
            clock.now += 0.01
            if tree.root.status is not Status.RUNNING:
                break
        ran[path.as_posix()] = tree.root.status.name
    loaded = sorted(name for name in sys.modules if name.split(".")[0] in BLOCKED)
    print(json.dumps({"modules": modules, "ran": ran, "loaded": loaded}))
""")


def _isolated(script: str) -> subprocess.CompletedProcess[str]:
    code = _BLOCKER + f"BLOCKED = {set(BLOCKED)!r}\n" + script
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, check=False)


def test_the_blocker_refuses_the_skill() -> None:
    done = _isolated("import placing_bt\n")
    assert done.returncode != 0
    assert "placing_bt is blocked in this test" in done.stderr


def test_the_engine_loads_and_ticks_the_built_in_trees_without_the_skill() -> None:
    done = _isolated(_LOAD_AND_TICK)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert {"py_trees_btcpp.trees.loader", "py_trees_btcpp.nodes.control",
            "py_trees_btcpp.scripting.interpreter", "py_trees_btcpp.registry"} \
        <= set(report["modules"])
    assert report["loaded"] == []
    fixtures = {f"tests/engine_trees/{name}.xml"
                for name in ("sequence_fallback", "retry_script", "subtree_remap")}
    assert fixtures <= set(report["ran"])
    assert "tests/kinematic/place.xml" not in report["ran"]  # it names the skill's nodes
    assert report["ran"] == dict.fromkeys(report["ran"], "SUCCESS")


def test_the_conformance_tests_pass_without_the_skill() -> None:
    script = ("import pytest\nsys.exit(pytest.main(['-o', 'addopts=', '-q', '-p', "
              f"'no:cacheprovider', '--noconftest', *{list(CONFORMANCE)!r}]))\n")
    done = _isolated(script)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
    summary = done.stdout.strip().splitlines()[-1]
    assert re.fullmatch(r"\d+ passed in .*", summary), summary  # none failed, none skipped
    assert int(summary.split()[0]) > 200  # both files, the BT.CPP oracle cases included
