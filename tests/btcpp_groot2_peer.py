"""BT.CPP's Groot2Publisher in a process of its own, ticked on command (for breakpoint tests).

A BT.CPP breakpoint blocks the ticking thread inside C++ while holding Python's GIL, so the
test's client cannot run in the same process. Usage: ``python btcpp_groot2_peer.py PORT``;
stdin: one JSON line ``{"document", "leaves", "sync"}``, then ``tick`` lines (each answered
``ticked``) until ``quit``. Prints ``ready`` once the publisher serves.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))


def main() -> int:
    import behaviortreepy as bt
    from btcpp_oracle import Case
    from groot2_harness import register_btcpp

    port = int(sys.argv[1])
    spec = json.loads(sys.stdin.readline())
    case = Case("peer", "", spec["leaves"], sync=tuple(spec["sync"]))
    factory = bt.BehaviorTreeFactory()
    register_btcpp(bt, factory, case)
    tree = factory.create_tree_from_text(spec["document"])
    publisher = bt.Groot2Publisher(tree, port)
    print("ready", flush=True)
    for line in sys.stdin:
        if line.strip() == "tick":
            tree.tick_once()
            print("ticked", flush=True)
        elif line.strip() == "quit":
            break
    del publisher
    return 0


if __name__ == "__main__":
    sys.exit(main())
