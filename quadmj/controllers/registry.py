"""Controller registry: built-in controllers plus the ``quadmj.controllers`` entry-point group.

A third-party package adds a controller without touching quadmj by declaring, in its own
``pyproject.toml``::

    [project.entry-points."quadmj.controllers"]
    my_controller = "my_package.module:MyController"

and the scenario then says ``controller: {name: my_controller}``. Controllers can also be added at
run time with :func:`register` (handy in tests and notebooks).
"""

from __future__ import annotations

import functools
import sys
from importlib import import_module
from importlib.metadata import entry_points

from quadmj.controllers.base import Controller
from quadmj.errors import ConfigError

GROUP = "quadmj.controllers"

# Built-ins are listed here too so that quadmj works from a source tree without installed metadata.
_BUILTIN = {
    "hierarchical_blf": "quadmj.controllers.hierarchical_blf:HierarchicalBLF",
    "lee_oracle": "quadmj.controllers.lee:LeeOracle",
    "lee_estimated": "quadmj.controllers.lee:LeeEstimated",
    "lee_ins": "quadmj.controllers.lee:LeeINS",
}
_runtime: dict[str, type[Controller]] = {}


@functools.lru_cache(maxsize=4)
def _installed(search_path: tuple[str, ...]) -> tuple[tuple[str, str], ...]:
    # Scanning the installed distributions costs ~13 ms, twice per scenario load (a sweep loads
    # thousands), so the scan is kept per sys.path: a changed path (a package added at run
    # time) scans again.
    return tuple((ep.name, ep.value) for ep in entry_points(group=GROUP))


def _targets() -> dict[str, str]:
    targets = dict(_BUILTIN)
    for name, value in _installed(tuple(sys.path)):
        targets.setdefault(name, value)
    return targets


def available() -> list[str]:
    """Names of every registered controller, sorted."""
    return sorted(set(_targets()) | set(_runtime))


def register(cls: type[Controller], name: str | None = None) -> type[Controller]:
    """Registers a controller class at run time (usable as a decorator)."""
    _runtime[name or cls.name] = cls
    return cls


def get(name: str) -> type[Controller]:
    """The controller class registered as ``name``.

    Raises:
      ConfigError: (key ``name``) if no controller has that name; the message lists the valid ones.
    """
    if name in _runtime:
        return _runtime[name]
    target = _targets().get(name)
    if target is None:
        raise ConfigError(
            "name", f"expected a registered controller ({', '.join(available())}), got {name!r}"
        )
    module, _, attr = target.partition(":")
    cls = getattr(import_module(module), attr)
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ConfigError("name", f"{target} is not a quadmj Controller subclass")
    return cls
