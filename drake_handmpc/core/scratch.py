"""The scratch plant context a LeafSystem evaluates its plant in.

:func:`declare_plant_context_scratch` declares, on a system, a cache entry holding one
default context of ``plant`` per system context, allocated once and never recomputed (no
prerequisites): the system writes the positions it measures into it and asks the plant for
poses. Its callbacks hold the plant only, not the system.
"""

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import ValueProducer


def declare_plant_context_scratch(system, plant):
    """Declares the ``plant_context`` scratch cache entry on ``system`` and returns it; read
    it with ``entry.get_mutable_cache_entry_value(context).GetMutableValueOrThrow()``."""
    return system.DeclareCacheEntry(
        "plant_context",
        ValueProducer(
            allocate=lambda: AbstractValue.Make(plant.CreateDefaultContext()),
            calc=lambda context, value: None,
        ),
        prerequisites_of_calc={system.nothing_ticket()},
    )
