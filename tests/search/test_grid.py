"""Grid search: exact Cartesian product in order, exhaustion."""
import itertools

import numpy as np
import pytest

from adverse_ros.errors import ConfigError
from adverse_ros.search import GridSearch, SearchExhausted, make_strategy


def test_enumerates_product_first_dimension_slowest():
    b = np.array([[0.0, 200.0], [0.0, 180.0], [-1.0, 1.0]])
    g = make_strategy("grid", b, resolution=[3, 2, 1])
    assert g.size == 6 and g.remaining == 6 and g.resolution == (3, 2, 1)
    expected = np.array(list(itertools.product([0.0, 100.0, 200.0], [0.0, 180.0], [0.0])))
    got = []
    while g.remaining:
        x = g.ask(4)
        got.append(x)
        g.tell(x, np.zeros(len(x)))
    np.testing.assert_array_equal(np.concatenate(got), expected)
    assert [len(x) for x in got] == [4, 2]  # the last ask returns the rows left
    with pytest.raises(SearchExhausted):
        g.ask()
    assert issubclass(SearchExhausted, ConfigError)


def test_int_resolution_and_midpoint():
    g = GridSearch(np.array([[0.0, 10.0], [2.0, 4.0]]), resolution=1)
    np.testing.assert_array_equal(g.ask(5), [[5.0, 3.0]])
    g5 = GridSearch(np.array([[0.0, 1.0]]))  # default resolution 5
    np.testing.assert_allclose(g5.ask(10)[:, 0], [0, 0.25, 0.5, 0.75, 1.0])
    assert g5.point(4)[0] == 1.0
    with pytest.raises(ConfigError, match="index"):
        g5.point(5)


@pytest.mark.parametrize("res", [0, -2, [3], [3, 0], 2.5, "3", True])
def test_bad_resolution(res):
    with pytest.raises(ConfigError, match="resolution"):
        GridSearch(np.array([[0.0, 1.0], [0.0, 1.0]]), resolution=res)
