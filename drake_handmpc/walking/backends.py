"""QP solver back ends of the LIPM MPC: daqp and Drake's OSQP.

Each back end is built once from the per-phase QP structures (Hessian, general
constraint rows) and keeps one persistent workspace per gait phase; a solve only
updates the linear cost and the bounds. The first ``num_simple_bounds``
variables (the slack) have simple bounds; ``lower`` and ``upper`` stack those
first, then the general rows. ``solve`` returns ``(solution or None, status)``.
"""

from __future__ import annotations

import numpy as np

from drake_handmpc.core.config import MpcConfig
from drake_handmpc.core.errors import ConfigError

INFINITY = 1e20
"""Stands for an absent bound; finite so no solver sees inf arithmetic."""


def make_backend(phases, num_simple_bounds: int, config: MpcConfig):
    """The back end ``config.solver`` names (``"daqp"`` or ``"osqp"``)."""
    backend = DaqpBackend if config.solver == "daqp" else OsqpBackend
    return backend(phases, num_simple_bounds, config)


class DaqpBackend:
    """One persistent daqp workspace per gait phase; per solve only f and bounds change."""

    def __init__(self, phases, num_simple_bounds: int, config: MpcConfig):
        import daqp

        self._models = []
        for phase in phases:
            n = phase.hessian.shape[0]
            rows = num_simple_bounds + phase.constraint_matrix.shape[0]
            model = daqp.Model()
            exitflag, _ = model.setup(
                np.ascontiguousarray(phase.hessian),
                np.zeros(n),
                np.ascontiguousarray(phase.constraint_matrix),
                np.full(rows, INFINITY),
                np.full(rows, -INFINITY),
                np.zeros(rows, dtype=np.int32),
            )
            if exitflag < 0:
                raise ConfigError(f"daqp setup failed with exitflag {exitflag} (Hessian not PD?)")
            model.settings = {"iter_limit": int(config.max_solver_iterations)}
            self._models.append(model)

    def solve(self, phase_index: int, linear, lower, upper):
        model = self._models[phase_index]
        model.update(f=linear, bupper=upper, blower=lower)
        x, _, exitflag, _ = model.solve()
        if exitflag < 1:
            return None, f"daqp exitflag {exitflag}"
        return np.array(x, dtype=float), "solved"


class OsqpBackend:
    """One reused Drake MathematicalProgram per gait phase, solved by Drake's OSQP."""

    def __init__(self, phases, num_simple_bounds: int, config: MpcConfig):
        from pydrake.solvers import MathematicalProgram, OsqpSolver, SolverOptions

        self._solver = OsqpSolver()
        if not self._solver.available():
            raise ConfigError("mpc.solver='osqp' but Drake's OsqpSolver is not available")
        self._options = SolverOptions()
        for name, value in (("eps_abs", config.osqp_eps), ("eps_rel", config.osqp_eps),
                            ("max_iter", int(config.max_solver_iterations) * 10)):
            self._options.SetOption(self._solver.solver_id(), name, value)
        self._programs = []
        for phase in phases:
            n = phase.hessian.shape[0]
            program = MathematicalProgram()
            x = program.NewContinuousVariables(n, "x")
            cost = program.AddQuadraticCost(phase.hessian, np.zeros(n), x, is_convex=True)
            matrix = np.vstack([np.eye(n)[:num_simple_bounds], phase.constraint_matrix])
            rows = matrix.shape[0]
            constraint = program.AddLinearConstraint(
                matrix, np.full(rows, -INFINITY), np.full(rows, INFINITY), x
            )
            self._programs.append((program, cost, constraint, phase.hessian))

    def solve(self, phase_index: int, linear, lower, upper):
        program, cost, constraint, hessian = self._programs[phase_index]
        cost.evaluator().UpdateCoefficients(hessian, linear, 0.0, is_convex=True)
        constraint.evaluator().set_bounds(lower, upper)
        result = self._solver.Solve(program, None, self._options)
        if not result.is_success():
            return None, f"osqp {result.get_solution_result()}"
        return np.array(result.GetSolution(), dtype=float), "solved"
