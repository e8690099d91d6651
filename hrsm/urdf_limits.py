"""What a URDF may describe: bounds checked before a parser sees the file, and after.

Shared by the Pinocchio loader (:mod:`hrsm.model.loading`) and the independent Kane reader
(:mod:`hrsm.kane`), and free of Pinocchio so that the latter stays independent of it.

* :data:`MAX_URDF_LINKS`: urdfdom and Pinocchio's URDF parser walk the kinematic tree
  recursively; a generated chain of ~3500 links overflows the default 8 MiB stack and kills
  the process (exit 139, measured with pinocchio 3 on this project's machine; a thread's
  smaller stack overflows sooner). 1000 links keeps a margin of 3.5x and is 5x the longest
  chain the benchmarks build (192 links).
* :data:`MAX_BODY_MASS`, :data:`MAX_LENGTH`, :data:`MAX_INERTIA`: magnitudes no robot has.
  The International Space Station, the heaviest and largest thing ever flown, is ~4.2e5 kg
  and ~110 m across; 1e6 kg and 1 km bound every body and every offset, and an inertia
  cannot exceed mass x length² = 1e12 kg m². Values beyond are typos or attacks (1e308 kg
  overflowed the inertia check to inf and passed).
"""

from __future__ import annotations

import re

from hrsm.errors import UrdfError

__all__ = [
    "MAX_BODY_MASS",
    "MAX_INERTIA",
    "MAX_LENGTH",
    "MAX_URDF_LINKS",
    "check_link_count",
    "check_magnitude",
]

#: Most ``<link>`` (and ``<joint>``) elements a URDF may have.
MAX_URDF_LINKS = 1000
#: Largest body mass [kg].
MAX_BODY_MASS = 1e6
#: Largest offset (joint origin, centre of mass) [m].
MAX_LENGTH = 1e3
#: Largest entry of an inertia tensor [kg m²].
MAX_INERTIA = MAX_BODY_MASS * MAX_LENGTH**2

_ELEMENT = {"link": re.compile(r"<\s*link[\s/>]"), "joint": re.compile(r"<\s*joint[\s/>]")}


def check_link_count(text: str, source: str = "<string>") -> None:
    """Raise :class:`UrdfError` if ``text`` has more than :data:`MAX_URDF_LINKS` links or joints.

    Counts the opening tags in the raw text, before any XML parser runs.
    """
    for name, pattern in _ELEMENT.items():
        count = sum(1 for _ in pattern.finditer(text))
        if count > MAX_URDF_LINKS:
            raise UrdfError(
                source,
                f"has {count} <{name}> elements: at most MAX_URDF_LINKS = {MAX_URDF_LINKS} "
                "are accepted (the URDF parsers walk the tree recursively)",
            )


def check_magnitude(source: str, what: str, value: float, bound: float, unit: str) -> None:
    """Raise :class:`UrdfError` if ``|value| > bound``, naming ``what``, the value and the bound."""
    if not abs(value) <= bound:
        raise UrdfError(
            source,
            f"{what} = {value!r} {unit} is beyond what a robot has: expected |x| <= {bound:g}",
        )
