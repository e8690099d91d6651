"""The paper's two scenarios as data, and the geometry they are built from."""

from hrsm.scenarios.wrapping import wrap_bend_angle, wrap_center_world, wrap_inradius

__all__ = ["wrap_bend_angle", "wrap_center_world", "wrap_inradius"]
