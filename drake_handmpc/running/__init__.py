"""Running: a scenario built into one Diagram, simulated and condensed, and its run folder.

- :mod:`.stacks`: what is added next to a station by port name (the walking MPC, the hand
  planner, the whole-body controller, loggers);
- :mod:`.commanders`: one commander per scenario task;
- :mod:`.simulation`: ``populate_diagram``, ``build_diagram``, ``simulate`` (either plant),
  the one run loop;
- :mod:`.run_log`: ``SimulationLog``, the one log of a run and its ``log.npz``;
- :mod:`.closed_loop`: the closed loop of a push on either plant and its summary;
- :mod:`.push_limits`: whether a push was recovered within the contact's limits;
- :mod:`.reduced_loop`: the reduced model's walking stack and shipped scenarios
  (``plant: lipm``);
- :mod:`.run_folder`: ``run.json``, the summary schema, ``scenario.yaml``, ``log.npz``.

May import: core, walking, contact_force, contact_planner, environment, hand, stations,
whole_body, scenarios.
"""
