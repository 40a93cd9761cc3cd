"""
The tracking laws, one per module, and their registry.

``ControllerConfig``, ``Command`` and the ``Controller`` base (with its prepare / reset / step
lifecycle) live in ``base``; each law in its own module; the registry is here, above them, so
nothing imports in a circle. ``make_controller(config, reference)`` builds the law that
``config.controller`` names.
"""

from typing import Dict, Type

from .base import (char_poly, Command, Controller, ControllerConfig, PARAMETERS,
                   reference_heading_rates)
from .flat import FlatTracker
from .mpc import MpcController
from .optimal import OptimalPlanController
from .paper import PaperController
from .replay import CommandReplay
from ..parameters import LAWS
from ..planner import Reference

#: Law name -> class; the names are the schema's choices for ``controller``.
REGISTRY: Dict[str, Type[Controller]] = {
    cls.name: cls for cls in (PaperController, FlatTracker, OptimalPlanController,
                              MpcController)}
CONTROLLERS = tuple(name for name in LAWS if name in REGISTRY)


def make_controller(config: ControllerConfig, reference: Reference) -> Controller:
    """Build the law named by ``config.controller``."""
    return REGISTRY[config.controller](config, reference)


__all__ = ['char_poly', 'Command', 'CommandReplay', 'Controller', 'ControllerConfig',
           'CONTROLLERS', 'FlatTracker', 'make_controller', 'MpcController',
           'OptimalPlanController', 'PaperController', 'PARAMETERS', 'reference_heading_rates',
           'REGISTRY']
