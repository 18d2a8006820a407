# The one place the version is written: pyproject.toml reads it from here (setuptools' attr, without
# importing), and reading it from the installed metadata instead cost 60 ms of every command's start.
__version__ = "0.1.0"
