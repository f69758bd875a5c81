"""The paper's satellite (fixtures/satellite/satellite.toml, or a configuration of the same
keys): its panel reduced, and its orbit and ground-test scenes, to simulate or sweep one
scene on its own. ``flexmb.pipeline`` runs the whole procedure on it."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional, Union

from . import _flexmb
from ._flexmb import Scene

PathLike = Union[str, "os.PathLike[str]"]


def panel(out: PathLike, modes: int, *, config: Optional[PathLike] = None,
          mesh: str = "built-in") -> Path:
    """The panel reduced with ``modes`` fixed-interface normal modes (interfaces R1..R4 at
    its hinge fittings) into ``out/panel_normal.modal``, reused while neither the
    configuration's panel model nor ``modes`` changes. Returns the modal file."""
    return Path(_flexmb.satellite_panel(os.fspath(out), modes, None if config is None else os.fspath(config), mesh))


def ground_test(cable_length: float, modal: PathLike, *, friction: Optional[float] = None,
                flexible: bool = True, end_time: Optional[float] = None,
                config: Optional[PathLike] = None) -> Scene:
    """The ground-test deployment: the main body on its turntable, cylindrical hinges,
    each yoke and panel hung from an anchor ``cable_length`` above it (the paper's Fig.
    12 sweeps it), the panels from ``modal`` (flexible, or rigid with its mass
    properties), Coulomb friction ``friction`` in the hinges if given."""
    return _flexmb.satellite_scene("ground", os.fspath(modal), cable_length, friction, flexible,
                                   end_time, None if config is None else os.fspath(config))


def orbit(modal: PathLike, *, flexible: bool = True, end_time: Optional[float] = None,
          config: Optional[PathLike] = None) -> Scene:
    """The free-floating deployment in orbit (no gravity, revolute hinges)."""
    return _flexmb.satellite_scene("orbit", os.fspath(modal), None, None, flexible, end_time,
                                   None if config is None else os.fspath(config))
