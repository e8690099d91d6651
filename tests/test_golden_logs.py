"""Refactors keep behaviour: the first 2 s of both scenarios reproduce the golden logs.

The golden files were recorded by ``tests/golden/record.py`` before the round-2 redesign; every
numeric channel of every case must match to 1e-10 (absolute, scaled by the channel's size when
it exceeds 1).
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.golden.record import CASES, GOLDEN_DIRECTORY, run_case

TOLERANCE = 1e-10


@pytest.mark.parametrize("name", sorted(CASES))
def test_run_reproduces_golden_log(name: str) -> None:
    with np.load(GOLDEN_DIRECTORY / f"{name}.npz", allow_pickle=False) as archive:
        golden = {key: archive[key] for key in archive.files}
    channels = run_case(name)
    assert sorted(channels) == sorted(golden), f"{name}: the logged channels changed"
    for key, expected in golden.items():
        actual = channels[key].astype(float)
        expected = expected.astype(float)
        assert actual.shape == expected.shape, f"{name}/{key}: shape {actual.shape}"
        scale = max(1.0, float(np.max(np.abs(expected), initial=0.0)))
        error = float(np.max(np.abs(actual - expected), initial=0.0))
        assert error <= TOLERANCE * scale, (
            f"{name}/{key}: differs by {error:.3g} (scale {scale:.3g})"
        )
