"""`load_run`: a trained run directory as NumPy arrays, without `aec export`."""

from __future__ import annotations

import os

from . import _aec

__all__ = ["load_run"]


def load_run(path: os.PathLike | str) -> dict:
    """Reads the run directory `path` (what `aec train` or a study member wrote).

    Returns a dict with ``name``, ``path``, ``seed``, ``config_toml`` (the resolved
    configuration) and ``config`` (it as a dict, parsed by ``tomllib``), ``metrics`` and
    ``tests`` (each a dict of column name to float64 array: ``metrics.csv`` and ``tests.csv``),
    and, once the run has a checkpoint, ``iteration`` (its training iteration),
    ``dictionaries`` (scale name to the float32 ``(256, K)`` atoms of the checkpoint, atoms as
    columns) and ``snapshots`` (``iterations`` and per scale a ``(test points, 256, K)`` array
    of the dictionaries at each test point). A missing or damaged file raises ``ValueError``
    naming it.
    """
    run = _aec.load_run(os.fspath(path))
    try:
        import tomllib
    except ImportError:  # Python < 3.11: the TOML text only.
        return run
    run["config"] = tomllib.loads(run["config_toml"])
    return run
