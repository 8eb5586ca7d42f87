"""The ``gurobi`` back end: the same hull-form MIQP data handed to gurobipy.

The model is :class:`~drake_handmpc.contact_planner.program.MiqpData` as it
is: binaries b (upper bound 0 where unreachable), the stacked rows of
:func:`~drake_handmpc.contact_planner.program.stacked_rows`, the one-hot row
and the per-candidate Hessian blocks. The answer is Gurobi's own: the
candidate with b = 1, its forces ``M x + e`` from Gurobi's x, and Gurobi's
objective. gurobipy is optional; the size-limited license from PyPI refuses
models over 200 variables once they have a quadratic term, reported as
``status = "skipped: license size"``.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse

from drake_handmpc.contact_planner.program import MiqpData, stacked_rows, variable_count

GUROBI_SIZE_LIMIT = 200
"""Variables the size-limited gurobipy license accepts once the model has a quadratic term."""


GUROBIPY_MISSING = ("{field}='gurobi' needs the gurobipy package, which is not installed: "
                    "pip install gurobipy (or the package's [gurobi] extra)")
"""The error text when the ``gurobi`` back end is asked for without gurobipy."""


def require_gurobipy(field: str = "method") -> None:
    """Raises ConfigError naming ``field`` and gurobipy when gurobipy does not import."""
    from drake_handmpc.core.errors import ConfigError

    if not gurobi_available():
        raise ConfigError(GUROBIPY_MISSING.format(field=field))


def gurobi_available() -> bool:
    """True when gurobipy imports (the PyPI wheel ships a size-limited license)."""
    try:
        import gurobipy  # noqa: F401
    except ImportError:
        return False
    return True


def solve_gurobi(data: MiqpData) -> dict:
    """Solves the MIQP of ``data`` with gurobipy.

    Returns a dict with index (int or None), forces (K, 3) N, cost N^2, status,
    reason and details (Gurobi's own runtime and status code). Raises ConfigError
    naming gurobipy when it is not installed.
    """
    K = data.K
    none = {"index": None, "forces": np.zeros((K, 3)), "cost": float("inf"), "details": {}}
    require_gurobipy()
    count = variable_count(data.N, K, data.formulation)
    if count > GUROBI_SIZE_LIMIT:
        return {**none, "status": "skipped: license size",
                "reason": f"{count} variables exceed the size-limited license's "
                          f"{GUROBI_SIZE_LIMIT}"}
    import gurobipy as gp

    A, lower, upper = stacked_rows(data)
    N, width = data.N, K * data.nv
    Q = scipy.sparse.lil_matrix((count, count))
    for i in range(N):
        index = np.concatenate([N + i * width + np.arange(width), [i]])
        Q[np.ix_(index, index)] = 0.5 * data.hessians[i]
    start = time.perf_counter()
    try:
        with gp.Env(empty=True) as env:
            env.setParam("OutputFlag", 0)
            env.start()
            with gp.Model(env=env) as model:
                vtype = np.array([gp.GRB.BINARY] * N + [gp.GRB.CONTINUOUS] * (count - N))
                lb = np.concatenate([np.zeros(N), np.full(count - N, -np.inf)])
                ub = np.concatenate([data.allowed.astype(float), np.full(count - N, np.inf)])
                z = model.addMVar(count, lb=lb, ub=ub, vtype=vtype)
                finite_upper = np.isfinite(upper)
                finite_lower = np.isfinite(lower)
                model.addMConstr(A[finite_upper], z, "<", upper[finite_upper])
                model.addMConstr(A[finite_lower], z, ">", lower[finite_lower])
                one = np.zeros((1, count))
                one[0, :N] = 1.0
                model.addMConstr(one, z, "=", np.ones(1))
                model.setMObjective(Q.tocsr(), None, 0.0, sense=gp.GRB.MINIMIZE)
                model.optimize()
                details = {"gurobi_runtime_s": float(model.Runtime),
                           "gurobi_status": int(model.Status),
                           "wall_with_env_s": time.perf_counter() - start}
                if model.Status != gp.GRB.OPTIMAL:
                    return {**none, "status": f"gurobi_status_{model.Status}",
                            "reason": f"Gurobi ended with status {model.Status}",
                            "details": details}
                values = np.asarray(z.X)
                cost = float(model.ObjVal)
    except gp.GurobiError as error:
        message = str(error)
        if "size-limited" in message or "Model too large" in message:
            return {**none, "status": "skipped: license size", "reason": message}
        return {**none, "status": f"gurobi_error: {message[:120]}", "reason": message}
    index = int(np.argmax(values[:N]))
    x = values[N + index * width:N + (index + 1) * width].reshape(K, data.nv)
    forces = np.einsum("kjv,kv->kj", data.M[index], x) + data.e[index]
    return {"index": index, "forces": forces, "cost": cost, "status": "gurobi_optimal",
            "reason": "", "details": details}
