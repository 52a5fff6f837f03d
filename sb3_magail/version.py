"""The package's version, read from ``version.txt`` (the one place it is written; ``setup.cfg`` reads it too).

A module of its own so that a module low in the package (``data``, ``experiments``) can stamp the version
without importing the package's face, which imports the algorithms.
"""

from pathlib import Path

__version__ = (Path(__file__).parent / "version.txt").read_text().strip()

__all__ = ["__version__"]
