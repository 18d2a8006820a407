# The one place the version is written: pyproject.toml reads it from here (setuptools' attr, without
# importing); reading the installed metadata at import cost the version() call, 4-9 ms (docs/decisions.md).
__version__ = "0.1.0"
