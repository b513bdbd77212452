"""Errors that quadmj reports to the user as one line: bad input (exit 2) and interruption.

The exit codes and the mapping of every other exception are in :mod:`quadmj._cli`.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A scenario (or command-line override) is malformed, unknown or out of range.

    Args:
      key: dotted key path inside the document, e.g. ``controller.gains.kp``.
      message: what is wrong, e.g. ``expected 3 numbers > 0, got [-1, 2]``.
      source: the file the key comes from (``--set`` for command-line overrides), filled in by the
        loader if the raiser does not know it.
    """

    def __init__(self, key: str, message: str, source: str | None = None):
        self.key = key
        self.message = message
        self.source = source
        super().__init__(self.format())

    def format(self) -> str:
        parts = [p for p in (self.source, self.key) if p]
        prefix = ": ".join(parts)
        return f"{prefix}: {self.message}" if prefix else self.message

    def with_source(self, source: str) -> ConfigError:
        return ConfigError(self.key, self.message, self.source or source)

    def under(self, prefix: str) -> ConfigError:
        """The same error with ``prefix`` prepended to its key path."""
        key = f"{prefix}.{self.key}" if self.key else prefix
        return ConfigError(key, self.message, self.source)


class InitialStateError(ValueError):
    """The initial state violates a controller's precondition (e.g. outside a barrier)."""


class Interrupted(Exception):
    """A run stopped by a signal, raised once its temporaries are cleaned up.

    The command-line mains exit with :attr:`exit_code` (128 + signal number: 130 for SIGINT,
    143 for SIGTERM) and print ``str(exc)`` as their one line.
    """

    def __init__(self, signum: int, message: str | None = None):
        import signal

        self.signum = int(signum)
        self.exit_code = 128 + self.signum
        try:
            name = signal.Signals(self.signum).name
        except ValueError:
            name = f"signal {self.signum}"
        super().__init__(message or f"interrupted by {name}")
