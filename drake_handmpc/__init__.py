"""drake_handmpc: a walking MPC with planned hand contacts, on Drake.

Implements and extends Mason, Rotella, Schaal and Righetti, "An MPC Walking
Framework With External Contact Forces", ICRA 2018.
"""

from drake_handmpc.errors import ConfigError, HandMpcError, SolverError

__version__ = "0.1.0"

__all__ = ["ConfigError", "HandMpcError", "SolverError", "__version__"]
