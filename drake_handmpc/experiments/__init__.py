"""The commands: one module per ``drake-handmpc`` subcommand (``add_arguments`` and
``run``), with its plots; ``drake_handmpc.cli`` dispatches to them. Nothing below this
package imports it (the command layer).

May import: core, walking, contact_force, contact_planner, environment, hand, stations,
whole_body, scenarios, running, rendering, sweeps.
"""
