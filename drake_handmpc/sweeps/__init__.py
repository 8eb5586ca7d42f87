"""The sweep runner every sweep command uses, and the push experiment it runs.

- :mod:`~drake_handmpc.sweeps.cases`: cases, their fingerprints, worker
  references, the sweep errors.
- :mod:`~drake_handmpc.sweeps.results`: the output folder (results log,
  manifest, derived outputs, archiving) and :class:`SweepResults`.
- :mod:`~drake_handmpc.sweeps.executors`: serial, process pool and Ray backends.
- :mod:`~drake_handmpc.sweeps.runner`: :func:`run_sweep` (the folder's layout,
  resume and signal rules are in its docstring) and the command-line plumbing.
- :mod:`~drake_handmpc.sweeps.workers`: cheap real workers (tests, ``bench-sweep``).
- :mod:`~drake_handmpc.sweeps.push`, :mod:`~drake_handmpc.sweeps.push_tables`:
  the push-recovery case, the force bisection, and the tables of its records;
  :mod:`~drake_handmpc.sweeps.push_readme`: across sweeps, a sweep's label and command
  line and the README's table of sweeps;
  :mod:`~drake_handmpc.running.push_limits`: when a push counts as recovered
  within the contact's limits, and what failed first when it did not.

The names below are the runner's public API; the push modules are imported on
their own.

May import: core, walking, environment, stations, scenarios, running.
"""

from drake_handmpc.sweeps.cases import (
    ExecutorUnavailableError,
    SweepCase,
    SweepError,
    SweepInterrupted,
    SweepMismatchError,
    canonical_json,
    fingerprint,
    grid_fingerprint,
    make_case,
    normalize_cases,
    resolve_worker,
    worker_reference,
)
from drake_handmpc.sweeps.executors import (
    EXECUTORS,
    RAY_INSTALL_HINT,
    RayConnection,
    connect_ray,
    default_workers,
    execute_case,
    import_ray,
)
from drake_handmpc.sweeps.results import (
    ARCHIVE_DIRNAME,
    LOCK_FILENAME,
    MANIFEST_FILENAME,
    RESULTS_FILENAME,
    SweepResults,
    load_results,
    read_manifest,
    read_records,
    save_figure,
    write_derived,
)
from drake_handmpc.sweeps.runner import (
    add_executor_arguments,
    run_sweep,
    run_sweep_cli,
    sweep_kwargs_from_args,
)

__all__ = [
    "ARCHIVE_DIRNAME", "EXECUTORS", "LOCK_FILENAME", "MANIFEST_FILENAME", "RAY_INSTALL_HINT",
    "RESULTS_FILENAME", "ExecutorUnavailableError", "RayConnection", "SweepCase", "SweepError",
    "SweepInterrupted", "SweepMismatchError", "SweepResults", "add_executor_arguments",
    "canonical_json", "connect_ray", "default_workers", "execute_case", "fingerprint",
    "grid_fingerprint", "import_ray", "load_results", "make_case", "normalize_cases",
    "read_manifest", "read_records", "resolve_worker", "run_sweep", "run_sweep_cli",
    "save_figure", "sweep_kwargs_from_args", "worker_reference", "write_derived",
]
