"""The magnetometer's slow noise (a first-order Gauss-Markov process) without scipy.signal:
the same sequence as lfilter, carried across blocks."""

import numpy as np
from scipy.signal import lfilter

from sim_stub.world import first_order_filter


def test_first_order_filter_matches_lfilter_with_state_over_blocks_of_any_length():
    rng = np.random.default_rng(7)
    a = float(np.exp(-1.0 / (50.0 * 0.8)))
    z = rng.standard_normal((1, 6))
    z_ref = z.copy()
    for m in (1, 5, 64, 65, 1500):
        e = rng.standard_normal((m, 6))
        y, z = first_order_filter(e, a, z)
        y_ref, z_ref = lfilter([1.0], [1.0, -a], e, axis=0, zi=z_ref)
        # 1e-9 nT on a 13 nT process: the same noise, not a look-alike
        assert np.allclose(y, y_ref, rtol=0, atol=1e-9)
        assert np.allclose(z, z_ref, rtol=0, atol=1e-9)


def test_an_empty_block_leaves_the_state_unchanged():
    z = np.array([[1.0, -2.0]])
    y, z2 = first_order_filter(np.zeros((0, 2)), 0.9, z)
    assert y.shape == (0, 2) and np.array_equal(z2, z)
