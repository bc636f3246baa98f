"""No memory grows over 1,000 calls of each entry point on one loaded terrain."""

import os
import sys

import numpy as np
import pytest

import hfta


def rss_mb():
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/statm")
def test_a_thousand_calls_hold_no_memory():
    h = np.add.outer(np.linspace(0, 0.3, 40), np.zeros(80))
    t = hfta.Terrain.from_arrays(h, 0.1, soil="dry-sand")
    paths = [np.array([[0.5, 0.5 + k * 0.5], [7.0, 1.0 + k * 0.5]]) for k in range(4)]
    loads, slips = np.linspace(10, 200, 64), np.linspace(-0.5, 0.5, 64)

    def calls():
        table = hfta.rank(t, paths, soil_samples=2, backend="cpu")
        assert len(table["name"]) == 4
        hfta.wheel("dry-sand", loads, slips)
        p = hfta.plan(t, (1.0, 1.5), (6.5, 2.5), candidates=4, backend="cpu")
        _ = (p.ranking, p.candidates, p.chosen, p.times)
        with pytest.raises(ValueError):
            hfta.rank(t, [np.zeros((3, 3))])

    for _ in range(100):  # allocators and caches settle
        calls()
    before = rss_mb()
    for _ in range(1000):
        calls()
    grown = rss_mb() - before
    # Measured: 0.0 MB here, and 62 MB when each call's Plan is kept alive (its batch and
    # maps): a leak of a plan, a terrain's plant or the arrays' buffers shows far above this.
    assert grown < 10.0, f"resident memory grew by {grown:.1f} MB over 1,000 calls"
