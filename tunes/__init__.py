"""The tunes that ship with quadmj (``*.yaml``, docs/tuning.md): data only.

This folder is the single copy. The build installs it as the data package ``quadmj.tunes`` beside
``quadmj.scenarios`` (see ``[tool.setuptools.package-dir]`` in pyproject.toml), so the files'
``../scenarios/NAME.yaml`` paths hold in a checkout and in an installed wheel alike;
``quadmj-tune NAME`` finds a tune here by name when no file ``NAME`` exists
(:func:`quadmj.resources.resolve_tune_target`).
"""
