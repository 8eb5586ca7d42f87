"""Releasing the Python systems of finished Drake diagrams.

pydrake never frees a ``LeafSystem`` written in Python whose output ports, events
or cache entries call its own bound methods: the C++ side holds those callbacks
where Python's garbage collector cannot see them. Such a system keeps its
attributes alive, and through the ports it stores (each port keeps its system
alive in the other direction) the whole Diagram with it. On the reduced plant
that is about 7.5 MiB per simulation, which a serial sweep piles up case after case.

Emptying the instance dictionaries of those systems breaks every cycle that runs
through Python: the Diagram, its contexts and logs are then freed by the next
collection. The system itself stays (the cycle Python system -> C++ system -> callback
-> Python system is invisible to the collector, a known pydrake limitation), and
with it its C++ side: ports, cache entries and the model values of its abstract state
(a WalkingPlan, the MPC's memory, ...). Five such systems per reduced-plant case made a
serial sweep creep by 0.25 MiB per case (``bench-sweep --memory-cases 100``: 156.7 MiB
at case 10, 179.2 MiB at case 100). So the callbacks do not hold their system either:
the release also empties the closure cells that hold it (the lambdas of its ports), and
the systems of the reduced plant hand bound methods to C++ through :class:`weak_method`.
After a case no Python system of it is left alive.

A released system cannot be used again, so only systems nobody holds any more may
be released: :func:`releasing_new_systems` releases those created inside its
``with`` block, which is what a sweep case is (its worker returns plain data).
"""

from __future__ import annotations

import contextlib
import gc
import sys
import weakref


def python_leaf_systems() -> list:
    """Every live ``LeafSystem`` instance whose class is written in Python."""
    if "pydrake.systems.framework" not in sys.modules:
        return []  # no system can exist yet; do not import Drake for nothing
    from pydrake.systems.framework import LeafSystem

    return [obj for obj in gc.get_objects()
            if isinstance(obj, LeafSystem) and hasattr(obj, "__dict__")
            and not type(obj).__module__.startswith("pydrake")]


def release_systems(systems) -> int:
    """Empties the instance dictionaries of ``systems`` and the closure cells that hold
    them (the lambdas their ports and cache entries call); returns how many were
    released."""
    count = 0
    for system in systems:
        state = vars(system)
        if state:
            state.clear()
            count += 1
        for referrer in gc.get_referrers(system):
            if type(referrer).__name__ == "cell" and referrer.cell_contents is system:
                referrer.cell_contents = None
    return count


class weak_method:  # noqa: N801  (used like a function, e.g. weak_method(self._calc))
    """A callback calling the bound method ``bound`` through a weak reference to its
    object, for the port callbacks a system hands to C++ (see the module docstring): the
    system stays alive through its Diagram, not through its own callbacks."""

    __slots__ = ("_method",)

    def __init__(self, bound):
        self._method = weakref.WeakMethod(bound)

    def __call__(self, *args):
        return self._method()(*args)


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
