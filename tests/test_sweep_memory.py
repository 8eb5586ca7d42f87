"""Flat memory over a serial sweep of reduced-plant runs.

pydrake never frees a Python LeafSystem whose ports or events call its own bound
methods, and such a system keeps its whole Diagram alive. Before the sweep runner
released the systems each case built, a serial sweep of the reduced plant (lipm-push's
closed loop) grew by 7.4-7.7 MiB per case, measured on 0.05 s and 0.3 s runs (the
Diagram, not the simulated time, is what stays); with the release alone it grew by
0.25 MiB per case (the systems' shells stayed), and now that their callbacks do not hold
them it stays flat (bench-sweep --memory-cases 100: 153.7 MiB at case 10, 153.4 MiB at
case 100). The bound below (30 MiB over 15 cases, 2 MiB per case) sits far from the
first: the test fails if the cases are kept alive again; the shells are counted exactly
by the next test.
"""

from drake_handmpc.experiments.bench_sweep import MEMORY_WORKER
from drake_handmpc.sweeps import runner

GROWTH_BOUND_MB = 30.0
"""Allowed growth from case 5 to case 20, MiB (15 cases at 7.4+ MiB leaked ~111 MiB)."""


def test_serial_sweep_of_the_reduced_plant_keeps_a_flat_memory(tmp_path):
    grid = [{"duration_s": 0.05, "force_n": 60.0, "case": index} for index in range(20)]
    results = runner.run_sweep(grid, MEMORY_WORKER, tmp_path, executor="serial",
                               progress=False)
    assert results.complete and not results.failed
    rss = [record["result"]["rss_mb_at_start"]
           for record in sorted(results.records, key=lambda r: r["case"]["case"])]
    growth = rss[-1] - rss[4]
    assert growth < GROWTH_BOUND_MB, rss


def test_a_reduced_plant_case_leaves_no_python_system_alive():
    """The five Python systems of a reduced-plant case (plant, MPC, hand planner, its
    vector ports, reduced hand) are freed once the case returns: their own port callbacks
    no longer keep them (and their C++ side) alive. Before, five empty shells per case
    stayed, and a serial sweep crept by 0.25 MiB per case."""
    from drake_handmpc.core.lifetime import python_leaf_systems
    from drake_handmpc.sweeps.executors import _run_worker

    before = len(python_leaf_systems())
    for index in range(2):
        _run_worker(MEMORY_WORKER, {"duration_s": 0.05, "force_n": 60.0, "case": index})
    assert len(python_leaf_systems()) == before


def test_released_systems_are_only_those_built_inside(tmp_path):
    """A system built before the block survives it intact; one built inside is emptied."""
    from pydrake.systems.framework import LeafSystem

    from drake_handmpc.core.lifetime import releasing_new_systems

    class Kept(LeafSystem):
        def __init__(self):
            super().__init__()
            self.payload = [1, 2, 3]

    kept = Kept()
    with releasing_new_systems():
        inside = Kept()
    assert kept.payload == [1, 2, 3]
    assert not vars(inside)
