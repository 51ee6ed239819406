"""The viewer's side of a recording: the layout a ``.rrd`` opens with (``default_blueprint``),
the ``rerun`` command of this environment, and ``verify_recording``, which checks a file with
``rerun rrd verify``. ``placing_bt.recording`` writes the files."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import rerun.blueprint as rrb


def default_blueprint() -> rrb.Blueprint:
    """The 3D world, the three pad images, the signals and the tree log."""
    world = rrb.Spatial3DView(name="world", origin="world", overrides={
        "world/tiago/collision_geometries": rrb.EntityBehavior(visible=False)})
    pads = rrb.Horizontal(
        rrb.Spatial2DView(name="left pad", origin="tactile/left"),
        rrb.Spatial2DView(name="right pad", origin="tactile/right"),
        rrb.Spatial2DView(name="merged + estimate", origin="tactile/merged"))
    signals = rrb.Tabs(
        rrb.TimeSeriesView(name="contact", origin="signals/contact"),
        rrb.TimeSeriesView(name="wrist force", origin="signals/wrench/force"),
        rrb.TimeSeriesView(name="wrist torque", origin="signals/wrench/torque"),
        rrb.TimeSeriesView(name="torso & fingers", origin="signals",
                           contents=["signals/torso_height", "signals/finger_opening"]))
    text = rrb.Tabs(
        rrb.TextLogView(name="tree log", origin="/", contents=["tree/log"]),
        rrb.TextDocumentView(name="tree", origin="tree/state"),
        rrb.TextDocumentView(name="result", origin="result"),
        rrb.TextDocumentView(name="IK", origin="ik/report"),
        rrb.BarChartView(name="IK rotation error", origin="ik/rotation_error"))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(world, text, row_shares=[3, 2]),
                       rrb.Vertical(pads, signals, row_shares=[1, 2]), column_shares=[3, 2]),
        collapse_panels=True)


def rerun_executable() -> str:
    """The ``rerun`` CLI of this interpreter's environment (else the one on PATH)."""
    beside = Path(sys.executable).with_name("rerun")
    if beside.exists():
        return str(beside)
    found = shutil.which("rerun")
    if found is None:
        raise FileNotFoundError("no 'rerun' executable next to the interpreter or on PATH")
    return found


def verify_recording(path: Path | str) -> None:
    """Run ``rerun rrd verify PATH``; raise RuntimeError with its output if it fails."""
    proc = subprocess.run([rerun_executable(), "rrd", "verify", str(path)],
                          capture_output=True, text=True, timeout=120, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"rerun rrd verify {path} failed (exit {proc.returncode}):\n"
                           f"{proc.stdout}{proc.stderr}")
