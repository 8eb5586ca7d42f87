"""Releasing the Python systems of finished Drake diagrams.

pydrake never frees a ``LeafSystem`` written in Python whose output ports, events
or cache entries call its own bound methods: the C++ side holds those callbacks
where Python's garbage collector cannot see them. Such a system keeps its
attributes alive, and through the ports it stores (each port keeps its system
alive in the other direction) the whole Diagram with it. On the reduced plant
that is about 7.5 MiB per simulation, which a serial sweep piles up case after case.

Emptying the instance dictionaries of those systems breaks every cycle that runs
through Python: the Diagram, its contexts and logs are then freed by the next
collection, and only the empty system shells (a few hundred bytes each) remain.
A released system cannot be used again, so only systems nobody holds any more may
be released: :func:`releasing_new_systems` releases those created inside its
``with`` block, which is what a sweep case is (its worker returns plain data).
"""

from __future__ import annotations

import contextlib
import gc
import sys


def python_leaf_systems() -> list:
    """Every live ``LeafSystem`` instance whose class is written in Python."""
    if "pydrake.systems.framework" not in sys.modules:
        return []  # no system can exist yet; do not import Drake for nothing
    from pydrake.systems.framework import LeafSystem

    return [obj for obj in gc.get_objects()
            if isinstance(obj, LeafSystem) and hasattr(obj, "__dict__")
            and not type(obj).__module__.startswith("pydrake")]


def release_systems(systems) -> int:
    """Empties the instance dictionaries of ``systems``; returns how many were released."""
    count = 0
    for system in systems:
        state = vars(system)
        if state:
            state.clear()
            count += 1
    return count


@contextlib.contextmanager
def releasing_new_systems():
    """Releases, on exit, every Python ``LeafSystem`` created inside the block.

    Nothing created inside may be used after the block (return plain data instead).
    """
    before = {id(system) for system in python_leaf_systems()}
    try:
        yield
    finally:
        gc.collect()
        release_systems(system for system in python_leaf_systems() if id(system) not in before)
        gc.collect()
