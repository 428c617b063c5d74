"""PE (16) and WAPE (17)."""
import numpy as np
import pytest

import ecp


def test_pe_by_hand():
    np.testing.assert_allclose(ecp.prediction_error([110.0, 95.0], 100.0), [0.10, 0.05])


def test_wape_by_hand():
    d = np.array([0.0, 50.0, 100.0])
    e = np.array([110.0, 104.0, 100.0])
    # weights 1, 0.5, 0; PE 0.10, 0.04, 0 -> (0.10 + 0.02) / 1.5 = 8 %
    assert ecp.wape_percent(d, e, 100.0) == pytest.approx(8.0)


def test_wape_rejects_garbage():
    with pytest.raises(ecp.InputError, match="finite"):
        ecp.wape_percent([0.0, np.nan], [1.0, 1.0], 1.0)
    with pytest.raises(ecp.InputError, match="equal length"):
        ecp.wape_percent([0.0, 1.0], [1.0], 1.0)
    with pytest.raises(ecp.InputError, match="non-zero"):
        ecp.wape_percent([0.0, 1.0], [1.0, 1.0], 0.0)


def test_wape_at_points_ignores_dwell_samples():
    pts = np.array([0.0, 50.0, 100.0])
    # the bus stands at 0 m for three samples (one of them badly off), then drives
    d = np.array([0.0, 0.0, 0.0, 50.0, 100.0])
    e = np.array([110.0, 150.0, 150.0, 104.0, 100.0])
    # point 0 takes the first prediction there (110): same as the hand case above, 8 %
    assert ecp.metrics.wape_at_points_percent(pts, d, e, 100.0) == pytest.approx(8.0)
