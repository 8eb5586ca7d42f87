"""The hand: its message, its planner system, its contact and its sensing.

- :mod:`.command`: ``HandMode`` (Algorithm 1's modes) and ``HandCommand``, the one message
  the hand planner sends (mode, target, chosen candidate, desired force);
- :mod:`.planner_system`: ``HandContactPlannerSystem``, Algorithm 1 as a LeafSystem over
  the contact MIQP;
- :mod:`.command_vectors`: ``HandCommandVectors``, the command unpacked into vectors for
  logs and the controller;
- :mod:`.contact_phase`: ``HandContactPhase``, the contact itself between a hand planner
  (the contact planner, or the reach task's commander) and the controller at 1 kHz, the
  only palm-side system;
- :mod:`.config`: ``HandConfig``, the scenario's ``hand`` block (which hand, its press
  depth, the planner system's tick, rest point and release, the contact phase's
  ``ContactPhaseConfig`` and the reach task's ``ReachConfig``);
- :mod:`.reach`: ``ReachCommander``, the ``reach`` task's scripted hand planner;
- :mod:`.palm`: the palm against a surface (the palm goal of a surface point, the hand
  sphere's gap, the touch), computed once for all of the above, and ``PalmAndShoulder``
  (the palm and shoulder points the hand planner reads on the humanoid);
- :mod:`.force_sensor`: ``HandForceSensor``, the simulated wrist sensor;
- :mod:`.reduced_hand`: ``ReducedHand``, the kinematic hand and wall of the reduced model.

May import: core, walking, contact_force, contact_planner.
"""
