"""The scenarios that ship with quadmj (``*.yaml``): data only.

This folder is the single copy. The build installs it as the data package ``quadmj.scenarios``
(see ``[tool.setuptools.package-dir]`` in pyproject.toml); ``quadmj NAME`` finds a scenario here by
name when no file ``NAME`` exists (:func:`quadmj.resources.resolve_scenario_target`).
"""
