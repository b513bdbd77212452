"""quadmj's MJCF model (``scene.xml`` includes ``quadrotor.xml``): data only.

This folder is the single copy of the model. The build installs it as the data package
``quadmj.assets`` (see ``[tool.setuptools.package-dir]`` in pyproject.toml) and the code reaches it
through ``importlib.resources`` (:mod:`quadmj.resources`), in a wheel and in an editable install
alike.
"""
