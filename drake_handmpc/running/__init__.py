"""Running: a scenario built into one Diagram, simulated and condensed, and its run folder.

- :mod:`.stacks`: what is added next to a station by port name (the walking MPC, the hand
  planner, the whole-body controller, loggers);
- :mod:`.commanders`: one commander per scenario task;
- :mod:`.simulation`: ``populate_diagram``, ``build_diagram``, ``simulate``, the log;
- :mod:`.closed_loop`: the humanoid closed loop and its summary;
- :mod:`.push_limits`: whether a push was recovered within the contact's limits;
- :mod:`.reduced_loop`: the reduced closed loop (``plant: lipm``);
- :mod:`.run_folder`: ``run.json``, the summary schema, ``scenario.yaml``, ``log.npz``.

May import: core, walking, contact_force, contact_planner, environment, hand, stations,
whole_body, scenarios.
"""
