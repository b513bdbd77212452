"""quadmj's MJCF models: the scene (``scene.xml``: floor, light, sky) and the vehicles
(``quadrotor.xml``, the paper's, and one ``<name>.xml`` per other airframe), attached into the
scene by ``quadmj.plant.load_spec``: data only.

This folder is the single copy of the models. The build installs it as the data package
``quadmj.assets`` (see ``[tool.setuptools.package-dir]`` in pyproject.toml) and the code reaches it
through ``importlib.resources`` (:mod:`quadmj.resources`), in a wheel and in an editable install
alike.
"""
