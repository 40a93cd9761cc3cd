"""
Paper fidelity: what the paper printed, kept apart from the production code.

The rows lambda_1, lambda_2 as printed below eq. (8) (wrong, erratum 2), the paper's law built on
them (for the erratum-4 test), and the paper's Table 3 in SI units (for comparison in reports).
The corrected law is ``controllers.paper.PaperController``.
"""

import math
from typing import Tuple

import numpy as np

from .controllers.paper import PaperController


def paper_printed_rows(phi: float, theta: float, d: float) -> np.ndarray:
    """Return lambda_1, lambda_2 exactly as printed below eq. (8) (wrong, erratum 2)."""
    b = phi - theta
    cb = math.cos(b)
    lam1 = [(math.cos(2 * phi - theta) + math.cos(2 * phi - 3 * theta) + 2 * math.cos(theta)) / cb,
            (math.sin(2 * phi - theta) - math.sin(2 * phi - 3 * theta) + 2 * math.sin(theta)) / cb,
            d * math.sin(b) / cb]
    lam2 = [(math.sin(2 * phi - theta) + math.sin(2 * phi - 3 * theta) + 4 * math.sin(theta)) / cb,
            (math.cos(2 * phi - theta) - math.cos(2 * phi - 3 * theta) + 4 * math.cos(theta)) / cb,
            d * math.sin(b) / cb]
    return np.array([lam1, lam2])


class PrintedRowsPaperController(PaperController):
    """The paper's law with lambda_1, lambda_2 exactly as printed (erratum 4: it diverges)."""

    name = 'paper'

    @staticmethod
    def rows(phi: float, theta: float, d: float) -> Tuple[np.ndarray, np.ndarray]:
        """Return the printed rows, in place of rows 1 and 3 of the corrected R^-1."""
        lam1, lam2 = paper_printed_rows(phi, theta, d)
        return lam1, lam2


#: The paper's Table 3, converted to SI units (m, m/s).
PAPER_TABLE3 = {
    'x': {'rms': 23.56e-3, 'min': 1.2e-7, 'max': 103.8e-3},
    'y': {'rms': 13.1e-3, 'min': 1e-6, 'max': 52.74e-3},
    'v': {'rms': 32.09e-3, 'min': 0.019e-3, 'max': 233.16e-3},
}
