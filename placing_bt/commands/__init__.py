"""The application commands: what ``placing-bt`` runs, built on the executive core.

The import arrows run one way: commands -> executive core (ports, trees, palette,
behaviours, runner, estimation, recording, faults) -> the Robot protocol (``robot``,
``scene``); ``sim_world`` implements the protocol and is reached only through a backend
(``placing_bt.backends``) except by the commands that need the simulator's ground truth
(``collect``, ``calibrate``, the benchmarks). Nothing in the core imports this package
(``tests/test_layout.py``).

- ``cli``: the ``placing-bt`` entry point (``run``, ``nodes``, ``bench``) and the
  registration of every other command, one line each;
- ``trial``: one trial, a tree file run against a fresh robot from a backend, with overrides
  and a recording (``run``, the campaign's and the fault suite's unit of work);
- ``inject`` and ``fault_suite``: ``placing-bt inject``, running a fault plan and the suite;
- ``train``: ``placing-bt train`` and ``placing-bt score``;
- ``evaluation``: ``placing-bt evaluate``, the paper's campaign (a package);
- ``collect`` and ``calibrate``: ``placing-bt collect`` (labelled grasps) and ``placing-bt
  calibrate`` (the pads' image statistics beside the real ones), on the simulated world;
- ``bench`` and ``bench_campaign``: ``placing-bt bench``.
"""
