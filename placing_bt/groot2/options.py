"""The ``--groot [PORT]`` and ``--btlog FILE`` options: their parsing and checks (light to
import: the server and its ZeroMQ load only when a run asks for them)."""

from __future__ import annotations

import argparse
from pathlib import Path

from py_trees_btcpp.diagnostics import BadInput

DEFAULT_PORT = 1667  # BT.CPP's Groot2Publisher default; the publisher takes PORT + 1
MIN_PORT, MAX_PORT = 1024, 65534


def groot_port(text: str) -> int:
    """argparse type of ``--groot PORT``."""
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not MIN_PORT <= port <= MAX_PORT:
        raise argparse.ArgumentTypeError(f"--groot {text!r}: a port number in {MIN_PORT}.."
                                         f"{MAX_PORT} (the publisher takes PORT + 1)")
    return port


def check_btlog(path: str | None) -> Path | None:
    """``--btlog FILE``: must end in .btlog (BadInput before anything runs)."""
    if path is None:
        return None
    if not path.endswith(".btlog"):
        raise BadInput(f"--btlog {path}: the file name must end in .btlog (BT.CPP's "
                       "FileLogger2 and Groot2 require it)")
    return Path(path)


def add_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--groot [PORT]`` and ``--btlog FILE`` to a command (docs/GROOT2.md)."""
    parser.add_argument("--groot", nargs="?", const=DEFAULT_PORT, type=groot_port,
                        metavar="PORT", help="serve the run to Groot2 on PORT and PORT+1 "
                                             f"(default {DEFAULT_PORT})")
    parser.add_argument("--btlog", metavar="FILE.btlog",
                        help="write the status transitions for Groot2's replay")
