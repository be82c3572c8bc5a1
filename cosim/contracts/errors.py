"""Errors a user can act on: each carries the message to print and the exit code.

Code anywhere in the project raises `UserError` (or a subclass) for bad input: a broken
scenario file, an unknown key, an impossible initial condition. The CLI prints the message
without a traceback and exits with the code.
"""


class UserError(Exception):
    """Bad input from the user, reported as `cosim: error: <message>` and exit code 2."""

    exit_code = 2

    def __init__(self, message: str, exit_code: int | None = None) -> None:
        super().__init__(message)
        if exit_code is not None:
            self.exit_code = exit_code


class ParameterError(UserError, ValueError):
    """An invalid model parameter; the message names the parameter and the allowed range."""


def require(condition: bool, name: str, value: object, expectation: str) -> None:
    """Raise ParameterError naming `name` unless `condition` holds (used in __post_init__)."""
    if not condition:
        raise ParameterError(f"invalid parameter {name}={value!r}: must be {expectation}")
