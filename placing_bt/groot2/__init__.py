"""Groot2 for running trees: BehaviorTree.CPP's Groot2 protocol and its ``.btlog`` file.

A run is watched as BT.CPP's ``Groot2Publisher`` serves it, and logged as its ``FileLogger2``
writes it, so that Groot2 shows our trees live and replays our runs (docs/GROOT2.md).

Modules, one concept each: ``protocol`` (headers, request types, status codes, transitions),
``layout`` (the tree as BT.CPP numbers and writes it: uids, full paths, the FULLTREE XML),
``monitor`` (a runner observer that turns ticks into BT.CPP's status transitions),
``encoding`` (blackboard values as BT.CPP's msgpack), ``server`` (the ZeroMQ server),
``btlog`` (the FileLogger2 file), ``options`` (the command-line options, light to import),
``session`` (a run's server and log, as a ``run_trial`` hook).
"""
