"""Open-loop replay of a command sequence (how the bound's optimal commands are replayed)."""

import numpy as np

from .base import Command, Controller, ControllerConfig
from ..planner import FlatSample, Reference


class CommandReplay(Controller):
    """
    Play a command sequence ``commands`` (N, 2) = [v, omega], one row per control period.

    Open loop: how the bound's optimal commands are replayed through ``simulate``.
    """

    name = 'replay'

    def __init__(self, config: ControllerConfig, reference: Reference,
                 commands: np.ndarray) -> None:
        super().__init__(config, reference)
        self.commands = np.asarray(commands, dtype=float)

    def reset(self, t: float, q: np.ndarray) -> None:
        """Nothing to initialise."""

    def command(self, q: np.ndarray, sample: FlatSample) -> Command:
        k = min(int(round(sample.t / self.config.dt)), len(self.commands) - 1)
        return Command(float(self.commands[k, 0]), float(self.commands[k, 1]))
