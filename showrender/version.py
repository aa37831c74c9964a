"""The package's version: one place, importable from every layer (the package's
``__init__`` re-exports it as ``showrender.__version__``)."""

__version__ = "0.1.0"
