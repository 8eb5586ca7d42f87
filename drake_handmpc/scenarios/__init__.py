"""Scenarios: the typed configuration of a run, its layered YAML loader and the shipped ones.

- :mod:`.scenario`: ``Scenario`` (one dataclass per concern), ``load_scenario``,
  ``list_scenarios``;
- ``*.yaml``: the shipped scenarios (package data).

May import: core, walking, contact_planner, environment, hand, whole_body (each concern's
schema).
"""
