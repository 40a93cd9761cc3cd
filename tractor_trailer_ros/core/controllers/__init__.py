"""
The tracking laws, one per module, and their registry.

``ControllerConfig``, ``Command`` and the ``Controller`` base (with its prepare / reset / step
lifecycle) live in ``base``; each law in its own module; the registry is here, above them, so
nothing imports in a circle. ``make_controller(config, reference)`` builds the law that
``config.controller`` names.
"""

import time
from typing import Dict, Optional, Type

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


def make_controller(config: ControllerConfig, reference: Reference,
                    background: bool = False) -> Controller:
    """
    Build the law named by ``config.controller``.

    ``background``: a law that solves as it goes (``mpc``) solves in a worker thread, so a
    step never waits for it (the node); else inside the step (the core's lock-step loops).
    """
    if config.train is not None and config.controller != MpcController.name:
        from .train_flat import TrainFlatController  # (a tugger train's: flat or mpc only)
        return TrainFlatController(config, reference)
    if config.controller == MpcController.name:
        return MpcController(config, reference, asynchronous=background)
    return REGISTRY[config.controller](config, reference)


def warm_up(config: ControllerConfig) -> Optional[str]:
    """
    Build now what the law of ``config`` builds before its first solve; return a line to log.

    ``mpc``: its NLP (seconds; then kept for every plan of the same settings); a train's too,
    whichever law tracks its plans (its goal approach drives with mpc, ``core.goal``). Raises
    what the build raises (the law then says so and drives with its fallback).
    """
    if config.controller != MpcController.name and config.train is None:
        return None
    from .mpc import POOL, settings_of
    t0 = time.monotonic()
    POOL.warm(settings_of(config))
    why = '' if config.controller == MpcController.name else ' (for the goal approach)'
    return f'mpc problem built in {time.monotonic() - t0:.2f} s{why}'


__all__ = ['char_poly', 'Command', 'CommandReplay', 'Controller', 'ControllerConfig',
           'CONTROLLERS', 'FlatTracker', 'make_controller', 'MpcController',
           'OptimalPlanController', 'PaperController', 'PARAMETERS', 'reference_heading_rates',
           'REGISTRY', 'warm_up']
