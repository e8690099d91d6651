"""The parameter tables: transcription of the paper and validation of every rule."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from hrsm.errors import HrsmWarning, InvalidParameterError
from hrsm.params import (
    PAPER_LINK,
    SCENARIO1_AXES,
    SCENARIO2_AXES,
    TABLE3_MATERIAL,
    ArmParameters,
    BaseParameters,
    ContactMaterial,
    LinkParameters,
    axes_from_letters,
    chain_arm,
    paper_arm,
)


def test_table2_link() -> None:
    assert PAPER_LINK.mass == 1.95
    np.testing.assert_allclose(PAPER_LINK.com, [0.0, 0.315 / 1.95, 0.0])
    np.testing.assert_allclose(
        np.diag(PAPER_LINK.inertia_com), [0.0073153846, 0.0027, 0.0051153846], atol=1e-9
    )
    assert PAPER_LINK.length == pytest.approx(0.2)


@pytest.mark.parametrize(
    ("letters", "planar_run"), [(SCENARIO1_AXES, range(6, 15)), (SCENARIO2_AXES, range(14, 25))]
)
def test_axis_tables(letters: str, planar_run: range) -> None:
    assert len(letters) == 24
    for joint in planar_run:
        assert letters[joint - 1] == "z", f"joint {joint} should turn about z"


def test_table1_and_4_spot_values() -> None:
    assert SCENARIO1_AXES[0] == "x" and SCENARIO1_AXES[18] == "y" and SCENARIO1_AXES[14] == "x"
    assert SCENARIO2_AXES[0] == "y" and SCENARIO2_AXES[12] == "x" and SCENARIO2_AXES[13] == "z"


def test_paper_arm_and_chains() -> None:
    arm = paper_arm(1)
    assert arm.n_links == 24 and arm.axes_array.shape == (24, 3)
    for n in (12, 48, 192):
        assert chain_arm(n).n_links == n
    with pytest.raises(InvalidParameterError, match="scenario"):
        paper_arm(3)


def test_table3_material() -> None:
    m = TABLE3_MATERIAL
    assert (m.robot_elastic_modulus, m.target_elastic_modulus) == (7.84e6, 70e9)
    assert (m.restitution, m.dynamic_friction, m.static_friction) == (0.7, 0.2, 0.4)
    expected = 1.0 / ((1 - 0.47**2) / 7.84e6 + (1 - 0.3**2) / 70e9)
    assert m.effective_modulus == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass": 0.0}, "link.mass"),
        ({"mass": -1.0}, "link.mass"),
        ({"mass": math.nan}, "link.mass"),
        ({"mass": "heavy"}, "link.mass"),
        ({"capsule_radius": 0.0}, "link.capsule_radius"),
        ({"first_moment": (0.0, math.inf, 0.0)}, "link.first_moment"),
        ({"first_moment": (0.0, 0.3)}, "link.first_moment"),
        ({"next_joint_position": (0.0, 0.0, 0.0)}, "link.next_joint_position"),
        # COM inertia not positive definite: I_O too small for the first moment
        ({"inertia_at_joint": (0.03, 0.0027, 0.056)}, "link.inertia_at_joint"),
        # triangle inequality violated at the COM: Iyy far larger than Ixx + Izz
        ({"inertia_at_joint": (0.0582, 0.5, 0.056)}, "link.inertia_at_joint"),
    ],
)
def test_link_validation(kwargs: dict, field: str) -> None:
    with pytest.raises(InvalidParameterError, match=field.replace(".", r"\.")):
        LinkParameters(**kwargs)


def test_triangle_inequality_message() -> None:
    with pytest.raises(InvalidParameterError, match="triangle inequality"):
        LinkParameters(inertia_at_joint=(0.0582, 0.5, 0.056))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass": -400.0}, "base.mass"),
        ({"inertia": (100.0, 100.0, 300.0)}, "base.inertia"),
        ({"inertia": (100.0, -1.0, 100.0)}, "base.inertia"),
        ({"mount_position": (0.0, math.nan, 0.0)}, "base.mount_position"),
    ],
)
def test_base_validation(kwargs: dict, field: str) -> None:
    with pytest.raises(InvalidParameterError, match=field.replace(".", r"\.")):
        BaseParameters(**kwargs)


def test_axis_count_must_match_links() -> None:
    with pytest.raises(InvalidParameterError, match="joint_axes") as info:
        ArmParameters(n_links=24, joint_axes=axes_from_letters("xz" * 11))
    assert "22 axes" in str(info.value) and "24" in str(info.value)


@pytest.mark.parametrize(
    ("axis", "message"),
    [((0.0, 0.0, 0.0), "non-zero"), ((0.0, math.nan, 1.0), "finite"), ((1.0, 0.0), "three")],
)
def test_bad_axis(axis: tuple, message: str) -> None:
    axes = [*axes_from_letters("xz"), axis]
    with pytest.raises(InvalidParameterError, match=r"joint_axes\[2\]") as info:
        ArmParameters(n_links=3, joint_axes=axes)
    assert message in str(info.value)


def test_non_unit_axis_is_normalised_with_warning() -> None:
    with pytest.warns(HrsmWarning, match=r"joint_axes\[1\]"):
        arm = ArmParameters(n_links=2, joint_axes=[(1.0, 0.0, 0.0), (0.0, 0.0, 2.0)])
    np.testing.assert_allclose(arm.joint_axes[1], (0.0, 0.0, 1.0))


def test_unit_axes_do_not_warn() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        paper_arm(2)


def test_bad_letter_and_link_count() -> None:
    with pytest.raises(InvalidParameterError, match=r"joint_axes\[1\]"):
        axes_from_letters("xw")
    with pytest.raises(InvalidParameterError, match="n_links"):
        ArmParameters(n_links=0, joint_axes=())
    with pytest.raises(InvalidParameterError, match="n_links"):
        chain_arm(-3)
    with pytest.raises(InvalidParameterError, match="joint_torque_limit"):
        ArmParameters(n_links=1, joint_axes=[(1.0, 0.0, 0.0)], joint_torque_limit=0.0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"robot_elastic_modulus": 0.0}, "robot_elastic_modulus"),
        ({"target_elastic_modulus": -1.0}, "target_elastic_modulus"),
        ({"robot_poisson_ratio": 0.5}, "robot_poisson_ratio"),
        ({"target_poisson_ratio": -0.1}, "target_poisson_ratio"),
        ({"restitution": 0.0}, "restitution"),
        ({"restitution": 1.2}, "restitution"),
        ({"static_friction": 0.1}, "static_friction"),
        ({"stribeck_velocity": 0.0}, "stribeck_velocity"),
    ],
)
def test_material_validation(kwargs: dict, field: str) -> None:
    with pytest.raises(InvalidParameterError, match=field):
        ContactMaterial(**kwargs)
