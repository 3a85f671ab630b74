"""Bundled data: engine specs, reference tables and the demo recording.

>>> from slapsig import datasets
>>> datasets.path("demo")            # doctest: +SKIP
"""

from model.data import datasets_root, path

__all__ = ["datasets_root", "path"]
