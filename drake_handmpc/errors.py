"""The package's one exception hierarchy."""


class HandMpcError(Exception):
    """Base class of every error drake_handmpc raises on purpose."""


class ConfigError(HandMpcError, ValueError):
    """A configuration value or input argument is invalid.

    The message names the offending field and quotes its value, e.g.
    ``ConfigError("mpc.horizon_steps=0 must be a positive integer")``.
    """
