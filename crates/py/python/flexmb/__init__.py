"""flexmb: flexible multibody dynamics by component mode synthesis.

The Rust crates of https://github.com/ (this repository) from Python, on their typed
API: shell models and their modes (``Model``, ``eigen``), reduced bodies (``reduce``,
``read_modal``), multibody scenes (``Scene``, ``simulate``), the paper's procedure
(``procedure``, ``pipeline``, the ``satellite`` preset) and parameter sweeps on Dask
(``sweep``). Long calls release the GIL and stop on Ctrl-C; every error is a
``FlexmbError`` carrying the command line's message. docs/python.md has the guide.
"""

from __future__ import annotations

from ._flexmb import FlexmbError, ModalBody, Model, Scene, __version__
from ._api import (
    EigenResult,
    Linearization,
    linearize,
    Report,
    Results,
    eigen,
    pipeline,
    procedure,
    read_modal,
    read_results,
    reduce,
    shell_model,
    simulate,
)
from . import satellite
from .sweep import sweep, write_manifest, SweepResult

__all__ = [
    "FlexmbError",
    "Model",
    "ModalBody",
    "Scene",
    "EigenResult",
    "Linearization",
    "linearize",
    "Results",
    "Report",
    "SweepResult",
    "shell_model",
    "eigen",
    "reduce",
    "read_modal",
    "simulate",
    "read_results",
    "procedure",
    "pipeline",
    "satellite",
    "sweep",
    "write_manifest",
    "__version__",
]
