"""The Groot2 server: BT.CPP's ``Groot2Publisher`` for a tree run here, over ZeroMQ.

A REP socket on ``port`` answers Groot2's requests (``protocol``); a PUB socket on
``port + 1`` announces a breakpoint that was reached. The server is a view of the run: the
status buffer and the recorded transitions come from a ``StatusMonitor``'s listener, the
blackboard is read, never written. Requests are served by a thread of their own, so a client
that asks nothing, asks garbage (an ``error`` reply) or goes away never stops a tick.

Hooks (breakpoints) sit before a node's tick (position 0, once its pre-conditions let it
tick) or after it (position 1, before its status is set, as BT.CPP 4.10 has them; 4.8 keeps
every hook before the tick). A breakpoint pauses the tick inside the runner, before the robot
advances: a paused run holds the robot's clock. As in BT.CPP, hooks are disabled (a paused
node resumes) when no request came for ``max_heartbeat_s``, and re-enabled when requests come
again. The hooks after the tick reach the tree through a post-tick hook that is added only
while one is set: without them the tick path has no such step.
"""

from __future__ import annotations

import json
import os
import struct
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import py_trees
import zmq
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from placing_bt.groot2 import encoding, protocol
from placing_bt.groot2.layout import Subtree, TreeLayout
from placing_bt.groot2.monitor import StatusMonitor
from placing_bt.groot2.options import DEFAULT_PORT
from py_trees_btcpp import blackboard
from py_trees_btcpp.nodes.decorators import SubTreeNode

POLL_MS = 100
BEFORE, AFTER = 0, 1  # a hook's position: before the node's tick, after it
MAX_TRANSITIONS = 1000  # what BT.CPP keeps while recording
_BOOKKEEPING = (blackboard.FAILURE_REASON, blackboard.FAILURES)  # ours, not the tree's


@dataclass
class Hook:
    uid: int
    enabled: bool = True
    mode: int = 0  # 0 BREAKPOINT (wait for an unlock), 1 REPLACE (return desired_status)
    once: bool = False
    desired_status: str = "SKIPPED"
    position: int = 0
    ready: bool = False
    wakeup: threading.Condition = field(default_factory=threading.Condition)

    def update(self, message: dict[str, Any]) -> None:
        self.enabled = bool(message["enabled"])
        self.once = bool(message["once"])
        self.mode = int(message["mode"])
        self.position = int(message["position"])
        self.desired_status = str(message["desired_status"])

    def to_json(self) -> dict[str, Any]:
        return {"enabled": self.enabled, "uid": self.uid, "mode": self.mode,
                "once": self.once, "desired_status": self.desired_status,
                "position": self.position}


class RequestError(Exception):
    """A request the server answers with ``error`` (the run is not touched)."""


class Groot2Server:
    """Serves ``layout``'s tree, fed by ``monitor``; ``start()`` binds, ``close()`` unbinds."""

    def __init__(self, layout: TreeLayout, monitor: StatusMonitor, *,
                 port: int = DEFAULT_PORT, max_heartbeat_s: float = 5.0) -> None:
        self.layout = layout
        self.monitor = monitor
        self.port = port
        self.max_heartbeat_s = max_heartbeat_s
        self.tree_uuid = _uuid4_bytes()
        self.xml = layout.xml().encode()
        self._lock = threading.Lock()
        self._offsets: dict[int, int] = {}
        buffer = bytearray()
        for node in layout.status_order():
            buffer += struct.pack("<H", node.uid)
            self._offsets[node.uid] = len(buffer)
            buffer.append(protocol.IDLE)
        self._buffer = buffer
        self._recording = False
        self._recording_start_us = 0
        self._transitions: deque[bytes] = deque(maxlen=MAX_TRANSITIONS)
        self._hooks: dict[int, dict[int, Hook]] = {BEFORE: {}, AFTER: {}}  # position -> uid
        self._last_request = time.monotonic()
        self._has_heartbeat = True
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._context: zmq.Context | None = None
        self._publisher: zmq.Socket | None = None
        self._publisher_lock = threading.Lock()
        self.thread_cpu_s = 0.0  # the CPU time the serving thread used, once it has ended
        self._declared = {index: _declared_keys(layout, index)
                          for index in range(len(layout.subtrees))}
        self._literals = {index: _literal_remappings(layout, index)
                          for index in range(len(layout.subtrees))}
        monitor.listeners.append(self.on_transition)

    # --- life ------------------------------------------------------------------------------
    def start(self) -> None:
        """Bind both sockets (zmq.ZMQError if a port is taken) and serve."""
        self._context = zmq.Context()
        server = self._context.socket(zmq.REP)
        publisher = self._context.socket(zmq.PUB)
        for socket in (server, publisher):
            socket.setsockopt(zmq.LINGER, 0)
            socket.setsockopt(zmq.SNDTIMEO, 1000)
        try:
            server.bind(f"tcp://*:{self.port}")
            publisher.bind(f"tcp://*:{self.port + 1}")
        except zmq.ZMQError:
            server.close()
            publisher.close()
            self._context.term()
            raise
        self._publisher = publisher
        self.monitor.after_gate = self.post_tick
        self._thread = threading.Thread(target=self._serve, args=(server,), daemon=True,
                                        name=f"groot2-{self.port}")
        self._thread.start()

    def close(self) -> None:
        """Stop serving, release every paused node, unbind."""
        self.monitor.gate = None
        self.monitor.after_gate = None
        self._stop.set()
        self.remove_all_hooks()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self._publisher is not None:
            self._publisher.close()
            self._publisher = None
        if self._context is not None:
            self._context.term()
            self._context = None

    def __enter__(self) -> Groot2Server:
        self.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # --- the run's side ----------------------------------------------------------------------
    def on_transition(self, uid: int, previous: int, new: int, timestamp_us: int) -> None:
        with self._lock:
            self._buffer[self._offsets[uid]] = protocol.buffer_code(previous, new)
            if self._recording:
                self._transitions.append(protocol.pack_transition(
                    max(0, timestamp_us - self._recording_start_us), uid, new))

    def pre_tick(self, behaviour: Behaviour) -> Status | None:
        """Before ``behaviour`` ticks (the monitor's gate): a breakpoint waits here for its
        unlock. As in BT.CPP, a node that is done (SUCCESS/FAILURE) does not stop."""
        hooks = self._hooks[BEFORE]
        if not hooks or behaviour.status in (Status.SUCCESS, Status.FAILURE):
            return None
        return self._fire(hooks, behaviour)

    def post_tick(self, behaviour: Behaviour) -> Status | None:
        """After ``behaviour``'s tick, before its status is reported (the monitor's after
        gate): as in BT.CPP 4.10, whatever the node returned, even when it was skipped."""
        hooks = self._hooks[AFTER]
        return self._fire(hooks, behaviour) if hooks else None

    def _fire(self, hooks: dict[int, Hook], behaviour: Behaviour) -> Status | None:
        node = self.layout.node_of(behaviour)
        hook = hooks.get(node.uid) if node is not None else None
        if hook is None:
            return None
        with hook.wakeup:
            if not hook.enabled:
                return None
        self._announce(hook.uid)
        with hook.wakeup:
            if hook.mode == 0:
                while not (hook.ready or not hook.enabled or self._stop.is_set()):
                    hook.wakeup.wait(POLL_MS / 1000)
                hook.ready = False
            if not hook.enabled or self._stop.is_set():
                return None
            desired, once = hook.desired_status, hook.once
        if once:
            with self._lock:
                if hooks.get(hook.uid) is hook:
                    self._forget(hook)
        return {"SUCCESS": Status.SUCCESS, "FAILURE": Status.FAILURE}.get(desired)

    def _announce(self, uid: int) -> None:
        header = protocol.RequestHeader(protocol.PROTOCOL_ID, protocol.BREAKPOINT_REACHED,
                                        int.from_bytes(os.urandom(4), "little")).pack()
        with self._publisher_lock:
            if self._publisher is not None:
                try:
                    self._publisher.send_multipart([header, str(uid).encode()])
                except zmq.ZMQError:
                    pass  # nobody listens: the breakpoint still holds

    # --- the server's side -------------------------------------------------------------------
    def _serve(self, socket: zmq.Socket) -> None:
        started = time.thread_time()
        poller = zmq.Poller()
        poller.register(socket, zmq.POLLIN)
        try:
            while not self._stop.is_set():
                if poller.poll(POLL_MS):
                    self._answer(socket)
                self._check_heartbeat()
        finally:
            socket.close()
            self.thread_cpu_s = time.thread_time() - started

    def _answer(self, socket: zmq.Socket) -> None:
        try:
            parts = socket.recv_multipart(zmq.NOBLOCK)
        except zmq.ZMQError:
            return
        self._last_request = time.monotonic()
        try:
            reply = self.handle(parts)
        except Exception as error:  # noqa: BLE001 - any bad request gets an error reply
            reply = [b"error", str(error).encode()]
        try:
            socket.send_multipart(reply)
        except zmq.ZMQError:
            pass  # the client went away; REP is ready for the next one after a send

    def handle(self, parts: list[bytes]) -> list[bytes]:
        """The reply to one request (RequestError, ValueError, KeyError: an error reply)."""
        if not parts:
            raise RequestError("empty request")
        request = protocol.parse_request_header(parts[0])
        head = protocol.reply_header(request, self.tree_uuid)
        kind = request.kind
        if kind == protocol.FULLTREE:
            return [head, self.xml]
        if kind == protocol.STATUS:
            with self._lock:
                return [head, bytes(self._buffer)]
        if kind in (protocol.REMOVE_ALL_HOOKS, protocol.DISABLE_ALL_HOOKS):
            if kind == protocol.REMOVE_ALL_HOOKS:
                self.remove_all_hooks()
            else:
                self.enable_all_hooks(enabled=False)
            return [head]
        if kind == protocol.HOOKS_DUMP:
            with self._lock:
                hooks = [hook.to_json() for position in (BEFORE, AFTER)
                         for hook in self._hooks[position].values()]
            return [head, json.dumps(hooks, separators=(",", ":"), sort_keys=True).encode()]
        if kind == protocol.GET_TRANSITIONS:
            with self._lock:
                records, self._transitions = b"".join(self._transitions), deque(
                    maxlen=MAX_TRANSITIONS)
            return [head, records]
        if len(parts) != 2:
            if kind in _TWO_PART:
                raise RequestError("must be 2 parts message")
            raise RequestError("Request not recognized")
        return self._handle_argument(kind, head, parts[1])

    def _handle_argument(self, kind: bytes, head: bytes, argument: bytes) -> list[bytes]:
        if kind == protocol.BLACKBOARD:
            return [head, self.blackboards(argument.decode())]
        if kind == protocol.HOOK_INSERT:
            message = json.loads(argument)
            for item in message if isinstance(message, list) else [message]:
                self.insert_hook(item)
            return [head]
        if kind == protocol.HOOK_REMOVE:
            message = json.loads(argument)
            if not self.remove_hook(int(message["uid"]), int(message["position"])):
                raise RequestError("Node ID not found")
            return [head]
        if kind == protocol.BREAKPOINT_UNLOCK:
            message = json.loads(argument)
            if not self.unlock(int(message["uid"]), int(message["position"]),
                               str(message["desired_status"]),
                               bool(message["remove_when_done"])):
                raise RequestError("Node ID not found")
            return [head]
        if kind == protocol.TOGGLE_RECORDING:
            return self._toggle_recording(head, argument)
        raise RequestError("Request not recognized")

    def _toggle_recording(self, head: bytes, command: bytes) -> list[bytes]:
        if command == b"start":
            with self._lock:
                self._recording = True
                self._recording_start_us = self.monitor.now_us
                self._transitions.clear()
            return [head, str(time.time_ns() // 1000).encode()]
        if command == b"stop":
            with self._lock:
                self._recording = False
        return [head]

    # --- blackboards -------------------------------------------------------------------------
    def blackboards(self, names: str) -> bytes:
        """BT.CPP's dump of the named subtree scopes (';'-separated): msgpack of
        {name: {key: value}} for the names that are subtrees, else null."""
        storage = dict(py_trees.blackboard.Blackboard.storage)
        dump: dict[str, Any] = {}
        by_name = {(subtree.instance or subtree.tree_id): index
                   for index, subtree in enumerate(self.layout.subtrees)}
        for name in names.split(";"):
            index = by_name.get(name)
            if index is not None:
                dump[name] = self._scope_values(index, storage)
        return encoding.pack(dump or None)

    def _scope_values(self, index: int, storage: dict[str, Any]) -> dict[str, Any] | None:
        scope = self.layout.subtrees[index].scope
        prefix = scope.rstrip("/") + "/"
        values: dict[str, Any] = dict.fromkeys(self._declared[index])
        values.update(self._literals[index])
        for key, value in storage.items():
            if key.startswith(prefix) and key not in _BOOKKEEPING:
                local = key[len(prefix):]
                if local and "/" not in local:
                    values[local] = encoding.exported(value)
        return values or None  # BT.CPP exports an empty blackboard as null

    # --- hooks -------------------------------------------------------------------------------
    def insert_hook(self, message: dict[str, Any]) -> None:
        uid, position = int(message["uid"]), int(message["position"])
        if position not in (BEFORE, AFTER):
            raise RequestError(f"hook position {position}: 0 (before the tick) or 1 (after)")
        with self._lock:
            hook = self._hooks[position].get(uid)
        if hook is None:
            if uid not in self.layout.by_uid:
                return  # BT.CPP ignores a hook on an unknown uid
            hook = Hook(uid)
            hook.update(message)
            with self._lock:
                self._hooks[position][uid] = hook
                if len(self._hooks[position]) == 1:  # the tick path asks only while one is set
                    if position == BEFORE:
                        self.monitor.gate = self.pre_tick
                    else:
                        self.monitor.hold_after_tick(True)
            return
        with hook.wakeup:
            was_breakpoint = hook.mode == 0
            hook.update(message)
            if was_breakpoint and hook.mode == 1:
                hook.ready = True
                hook.wakeup.notify_all()

    def _forget(self, hook: Hook) -> None:
        """Drop ``hook`` from its position's hooks (the caller holds the lock)."""
        hooks = self._hooks[hook.position]
        del hooks[hook.uid]
        if not hooks:
            if hook.position == BEFORE:
                self.monitor.gate = None
            else:
                self.monitor.hold_after_tick(False)

    def unlock(self, uid: int, position: int, desired: str, remove: bool) -> bool:
        with self._lock:
            hook = self._hooks.get(position, {}).get(uid)
        if hook is None:
            return False
        with hook.wakeup:
            hook.desired_status = desired if desired in ("SUCCESS", "FAILURE") else "SKIPPED"
            hook.once |= remove
            if hook.mode == 0:
                hook.ready = True
                hook.wakeup.notify_all()
        return True

    def remove_hook(self, uid: int, position: int) -> bool:
        with self._lock:
            hook = self._hooks.get(position, {}).get(uid)
            if hook is not None:
                self._forget(hook)
        if hook is None:
            return False
        with hook.wakeup:
            hook.enabled = False
            hook.wakeup.notify_all()
        return True

    def remove_all_hooks(self) -> None:
        with self._lock:
            keys = [(uid, position) for position, hooks in self._hooks.items() for uid in hooks]
        for uid, position in keys:
            self.remove_hook(uid, position)

    def enable_all_hooks(self, *, enabled: bool) -> None:
        with self._lock:
            hooks = [hook for position in self._hooks.values() for hook in position.values()]
        for hook in hooks:
            with hook.wakeup:
                hook.enabled = enabled
                hook.wakeup.notify_all()

    def _check_heartbeat(self) -> None:
        alive = time.monotonic() - self._last_request < self.max_heartbeat_s
        if alive != self._has_heartbeat:
            self._has_heartbeat = alive
            self.enable_all_hooks(enabled=alive)


_TWO_PART = (protocol.BLACKBOARD, protocol.HOOK_INSERT, protocol.HOOK_REMOVE,
             protocol.BREAKPOINT_UNLOCK, protocol.TOGGLE_RECORDING)


def _uuid4_bytes() -> bytes:
    """16 random bytes with the UUID v4 version and variant bits, as BT.CPP makes them."""
    raw = bytearray(os.urandom(protocol.UUID_SIZE))
    raw[6] = (raw[6] & 0x4F) | 0x40
    raw[8] = (raw[8] & 0xBF) | 0x80
    return bytes(raw)


def _declared_keys(layout: TreeLayout, index: int) -> set[str]:
    """Keys BT.CPP creates in subtree ``index`` when it builds the tree: every ``{key}`` of a
    node's port that is not remapped to the outer scope (they read null until written)."""
    subtree: Subtree = layout.subtrees[index]
    keys: set[str] = set()
    for node in subtree.nodes:
        if isinstance(node.behaviour, SubTreeNode):
            continue
        for name, text in node.element.attrib.items():
            if name.startswith("_") or name in ("name", "ID"):
                continue
            key = text[1:-1] if len(text) >= 3 and text[0] == "{" and text[-1] == "}" else None
            if key is None or key.startswith("@"):
                continue
            if key == "=":
                key = name
            owner = _owner(layout, index, key)
            if owner == index:
                keys.add(key)
    return keys


def _literal_remappings(layout: TreeLayout, index: int) -> dict[str, str]:
    """What BT.CPP stores as strings in a subtree's blackboard when it builds the tree: the
    instance's literal port values (``retract="0.1"``) and the literal defaults of the
    subtree model's ports the instance leaves unset (without _autoremap)."""
    if index == 0:
        return {}
    instance = _instance_node(layout, index).element
    given = {name: text for name, text in instance.attrib.items()
             if not name.startswith("_") and name not in ("name", "ID")}
    if instance.get("_autoremap", "false").lower() not in ("true", "1"):
        for name, text in layout.subtree_defaults.get(layout.subtrees[index].tree_id,
                                                      {}).items():
            given.setdefault(name, text)
    return {name: text for name, text in given.items()
            if not (len(text) >= 3 and text.startswith("{") and text.endswith("}"))}


def _owner(layout: TreeLayout, index: int, key: str) -> int:
    """The subtree whose blackboard holds ``key`` as seen from subtree ``index``."""
    while index > 0:
        instance = _instance_node(layout, index)
        remapped = instance.element.get(key)
        autoremap = instance.element.get("_autoremap", "false").lower() in ("true", "1")
        if remapped is None and not autoremap:
            return index
        if remapped is not None and not (remapped.startswith("{") and remapped.endswith("}")):
            return index
        if remapped is not None and remapped not in ("{=}",):
            key = remapped[1:-1]
        index = instance.subtree
    return index


def _instance_node(layout: TreeLayout, index: int) -> Any:
    first = layout.subtrees[index].nodes[0]
    parent = first.behaviour.parent
    return layout.node_of(parent)

