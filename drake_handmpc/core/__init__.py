"""The foundation: what every other package shares and nothing of the package it needs.

- :mod:`.errors`: the one exception hierarchy and the line a refused run prints;
- :mod:`.validation`: the small validators that raise ``ConfigError`` naming the field;
- :mod:`.checks`: checks declared on a configuration field, and ``validate_fields``;
- :mod:`.config`: the robot, gait, MPC and push schemas;
- :mod:`.yaml_check`: YAML text checked against a schema before Drake's loader reads it;
- :mod:`.lipm`: the linear inverted pendulum and the paper's ZMP maps;
- :mod:`.contacts`: a hand-contact candidate (point, surface frame, friction pyramid), the
  type the environment yields and Stage 2, the hand and the renderer read;
- :mod:`.lifetime`: releasing the Python systems of finished Drake diagrams;
- :mod:`.scratch`: the scratch plant context a LeafSystem evaluates its plant in.

May import: none (the foundation).
"""
