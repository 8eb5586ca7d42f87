"""The stations and plants: the simulated world and robot, as Diagrams with named ports.

- :mod:`.station`: ``make_humanoid_station`` and ``make_reduced_station`` (the plant, its
  surfaces, the push, the sensors and monitors), ``add_scenario_plant``;
- :mod:`.humanoid`: the humanoid model (its SDF, its pinned names, the nominal stance);
- :mod:`.lipm_plant`: ``LipmPlant``, the reduced plant (a point mass on two box feet);
- :mod:`.sources`: the push, the CoM estimator and the fall monitor of the humanoid station;
- :mod:`.falls`: the one definition of a fall and the monitor that stops a run at one.

Controllers and planners stay outside a station (``running.stacks`` adds them by port).

May import: core, walking, environment, hand, models (the SDF files, package data).
"""
