"""Table-3 metrics."""

import numpy as np
import pytest

from tractor_trailer_ros.core.metrics import summary, tracking_errors, TrackingSeries


def _series(n=5):
    t = np.arange(n) * 0.5
    return TrackingSeries(t, np.array([0, 1, 2, 3, 4.0]), np.zeros(n), np.array([0, 1, 2, 3, 2.0]),
                          np.array([0, 0, 0, 0, -1.0]), np.ones(n), np.full(n, 1.5),
                          np.ones(n), np.zeros(n))


def test_summary_uses_magnitudes():
    s = summary(np.array([-3.0, 4.0]))
    assert s == {'rms': pytest.approx(np.sqrt(12.5)), 'min': 3.0, 'max': 4.0}


def test_tracking_errors_by_hand():
    e = tracking_errors(_series())
    assert e['x'] == {'rms': pytest.approx(np.sqrt(4 / 5)), 'min': 0.0, 'max': 2.0}
    assert e['y']['max'] == 1.0
    assert e['v']['rms'] == pytest.approx(0.5)
    assert e['v_tractor']['rms'] == pytest.approx(1.0)
    assert e['position']['max'] == pytest.approx(np.sqrt(5))
    # J: trapezoid over the squared norm [0, 0, 0, 0, 5] with dt = 0.5
    assert e['position']['integral_sq'] == pytest.approx(0.5 * 5 * 0.5)


def test_window_and_validation():
    w = _series().window(0.4, 1.1)
    assert list(w.t) == [0.5, 1.0]
    with pytest.raises(ValueError, match='empty'):
        _series().window(10, 11)
    with pytest.raises(ValueError, match='shape'):
        TrackingSeries(np.zeros(3), *[np.zeros(2)] * 8)
