"""The run log's buffer: what each kind of value writes, and the shape check of every channel."""

from __future__ import annotations

import numpy as np
import pytest

from hrsm.errors import InvalidParameterError
from hrsm.sim.log import LogBuffer


def test_values_of_every_kind_land_in_their_rows() -> None:
    log = LogBuffer(10)
    for k in range(3):
        log.record(
            {
                "time": 0.5 * k,  # Python float
                "steps": k,  # Python int: a float channel
                "saturated": k == 1,  # Python bool: a bool channel
                "depth": np.float64(2.0 * k),  # numpy scalar
                "flag": np.bool_(k != 1),
                "q": np.full(4, float(k)),  # array of the row's shape
                "list": [k, 2 * k],  # converted
                "ints": np.array([k, k + 1]),  # int array: cast to the float channel
            }
        )
    arrays = log.arrays()
    np.testing.assert_array_equal(arrays["time"], [0.0, 0.5, 1.0])
    assert arrays["steps"].dtype == float and arrays["steps"].tolist() == [0.0, 1.0, 2.0]
    assert arrays["saturated"].dtype == bool and arrays["saturated"].tolist() == [0, 1, 0]
    assert arrays["flag"].dtype == bool and arrays["flag"].tolist() == [1, 0, 1]
    np.testing.assert_array_equal(arrays["depth"], [0.0, 2.0, 4.0])
    np.testing.assert_array_equal(arrays["q"][2], np.full(4, 2.0))
    np.testing.assert_array_equal(arrays["list"], [[0, 0], [1, 2], [2, 4]])
    assert arrays["ints"].dtype == float
    np.testing.assert_array_equal(arrays["ints"], [[0, 1], [1, 2], [2, 3]])


@pytest.mark.parametrize(
    ("name", "value", "shape"),
    [
        ("q", np.zeros(3), "(3,)"),  # a shorter array
        ("q", np.zeros((4, 1)), "(4, 1)"),
        ("q", 1.0, "()"),  # a scalar would broadcast into the row: refused
        ("time", np.zeros(1), "(1,)"),  # a one-element array into a scalar channel
        ("time", [1.0], "(1,)"),
        ("q", [1.0, 2.0], "(2,)"),
    ],
)
def test_a_value_of_another_shape_is_refused_naming_its_channel(
    name: str, value: object, shape: str
) -> None:
    log = LogBuffer(10)
    log.record({"time": 0.0, "q": np.zeros(4)})
    sample: dict[str, object] = {"time": 1.0, "q": np.ones(4)}
    sample[name] = value
    with pytest.raises(InvalidParameterError, match=rf"log channel '{name}'.*{shape}"):
        log.record(sample)


def test_a_channel_that_appears_later_starts_with_zeros_and_growth_keeps_rows() -> None:
    log = LogBuffer(5000)
    log.record({"time": 0.0})
    for k in range(1, 2500):  # past two doublings of the 1024 initial rows
        log.record({"time": float(k), "late": np.full(2, float(k))})
    arrays = log.arrays()
    assert arrays["late"].shape == (2500, 2)
    np.testing.assert_array_equal(arrays["late"][0], [0.0, 0.0])
    np.testing.assert_array_equal(arrays["late"][2499], [2499.0, 2499.0])
    np.testing.assert_array_equal(arrays["time"], np.arange(2500.0))


def test_samples_beyond_the_capacity_are_dropped() -> None:
    log = LogBuffer(2)
    for k in range(4):
        log.record({"time": float(k)})
    assert log.count == 2
    np.testing.assert_array_equal(log.arrays()["time"], [0.0, 1.0])


def test_a_channel_a_sample_omits_keeps_zeros_in_that_row() -> None:
    log = LogBuffer(3000)
    for k in range(2100):  # past a doubling
        sample = {"time": float(k)}
        if k % 3 == 0:
            sample["force"] = np.full(2, float(k + 1))
        log.record(sample)
    force = log.arrays()["force"]
    assert force.shape == (2100, 2)
    np.testing.assert_array_equal(force[2097], [2098.0, 2098.0])
    np.testing.assert_array_equal(force[1::3], 0.0)
    np.testing.assert_array_equal(force[2::3], 0.0)


def _sample(k: int) -> dict[str, object]:
    """A sample of row-like channels (time, q, a part of q) and others (a flag, a matrix)."""
    q = np.arange(4.0) + k
    return {
        "time": 0.5 * k,
        "q": q,
        "saturated": k % 2 == 1,
        "head": q[:2],
        "matrix": np.full((2, 3), float(k)),
    }


def test_packed_channels_equal_the_ones_written_one_by_one() -> None:
    # the same samples, once channel by channel and once with time, q and its head packed
    # into a row of 6 columns [t | q | unused], past a doubling of the 1024 initial rows
    plain, packed = LogBuffer(3000), LogBuffer(3000)
    plain.record(_sample(0))
    packed.record(_sample(0))
    names = packed.pack(6, {"time": slice(0, 1), "q": slice(1, 5), "head": slice(1, 3)})
    assert names == {"time", "q", "head"}
    row = np.zeros(6)
    for k in range(1, 2100):
        sample = _sample(k)
        plain.record(sample)
        row[0], row[1:5], row[5] = sample["time"], sample["q"], -1.0
        packed.record({key: sample[key] for key in ("saturated", "matrix")}, row)
    expected, actual = plain.arrays(), packed.arrays()
    assert list(actual) == list(expected)  # the channels' order too
    for name, array in expected.items():
        assert actual[name].dtype == array.dtype and actual[name].shape == array.shape, name
        np.testing.assert_array_equal(actual[name], array, err_msg=name)
    assert packed.bytes_per_sample == plain.bytes_per_sample


def test_pack_leaves_a_channel_that_does_not_fit_and_refuses_a_second_pack() -> None:
    log = LogBuffer(10)
    log.record(_sample(0))
    # the flag is bool, the matrix 2-D, q's columns one too few, "missing" has no channel
    names = log.pack(
        8,
        {
            "saturated": slice(0, 1),
            "matrix": slice(0, 6),
            "q": slice(1, 4),
            "missing": slice(0, 1),
            "time": slice(7, 8),
        },
    )
    assert names == {"time"}
    with pytest.raises(InvalidParameterError, match="log pack"):
        log.pack(8, {"time": slice(7, 8)})
