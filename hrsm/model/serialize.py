"""Rebuild parameters and worlds from their JSON form (``run.json``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from hrsm.errors import InvalidParameterError
from hrsm.model.robot import Robot
from hrsm.model.world import Cylinder, FreeObject, World
from hrsm.params import ArmParameters, BaseParameters, LinkParameters

__all__ = ["arm_from_dict", "cylinder_from_dict", "world_from_run_info"]


def _tuple3(value: Any) -> tuple[float, float, float]:
    return (float(value[0]), float(value[1]), float(value[2]))


def arm_from_dict(data: Mapping[str, Any]) -> ArmParameters:
    """An :class:`ArmParameters` from ``dataclasses.asdict`` output (as in run.json)."""
    try:
        link = dict(data["link"])
        base = dict(data["base"])
        for key in ("first_moment", "inertia_at_joint", "next_joint_position"):
            link[key] = _tuple3(link[key])
        for key in ("inertia", "mount_position"):
            base[key] = _tuple3(base[key])
        fields = {k: v for k, v in data.items() if k not in ("link", "base", "joint_axes")}
        return ArmParameters(
            joint_axes=tuple(_tuple3(a) for a in data["joint_axes"]),
            link=LinkParameters(**link),
            base=BaseParameters(**base),
            **fields,
        )
    except (KeyError, TypeError) as error:
        raise InvalidParameterError("arm", str(error), "an ArmParameters description") from None


def cylinder_from_dict(data: Mapping[str, Any]) -> Cylinder:
    """A :class:`Cylinder` from its dict form."""
    try:
        return Cylinder(
            name=data["name"],
            radius=data["radius"],
            length=data["length"],
            center=_tuple3(data["center"]),
            axis=_tuple3(data["axis"]),
        )
    except (KeyError, TypeError) as error:
        raise InvalidParameterError(
            "cylinder", str(error), "name, radius, length, center, axis"
        ) from None


def world_from_run_info(info: Mapping[str, Any]) -> World:
    """The :class:`World` a run was simulated in, from its ``run.json`` contents."""
    arm = arm_from_dict(info["arm"])
    robot = Robot.from_params(arm, info["base_motion"])
    obstacles = [cylinder_from_dict(c) for c in info.get("obstacles") or []]
    free = info.get("free_object")
    free_object = FreeObject(cylinder_from_dict(free["cylinder"]), free["mass"]) if free else None
    return World(robot, obstacles, free_object)
