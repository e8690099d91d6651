"""Load a URDF into Pinocchio safely, and check what urdfdom accepts silently.

urdfdom (behind ``pinocchio.buildModelFromXML``) builds a massless link when a mass is NaN or
unparsable and only prints "Error: ..." to the C++ stderr; it accepts negative masses,
non-physical inertias and zero axes. This module:

    1. rejects any document containing ``<!DOCTYPE`` or ``<!ENTITY`` before a parser sees it
       (entity expansion and external entities are an attack surface, and yourdfpy's fallback
       parser resolves them);
    2. captures the C++ stderr during parsing and fails on its "Error" lines;
    3. validates the resulting model: finite values, positive masses on moving bodies,
       positive-definite pseudo-inertia, the expected joint types and axes.
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pinocchio as pin

from hrsm.errors import UrdfError
from hrsm.params import BaseMotion
from hrsm.urdf_limits import (
    MAX_BODY_MASS,
    MAX_INERTIA,
    MAX_LENGTH,
    check_link_count,
    check_magnitude,
)

__all__ = [
    "BASE_JOINT_NAME",
    "build_pinocchio_model",
    "read_urdf_text",
    "reject_unsafe_xml",
    "validate_model",
]

#: Name of the spherical root joint of the attitude-free base.
BASE_JOINT_NAME = "base_attitude"

_UNSAFE_XML = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)


def reject_unsafe_xml(text: str, source: str = "<string>") -> None:
    """Raise :class:`UrdfError` if ``text`` declares a DOCTYPE or an ENTITY."""
    match = _UNSAFE_XML.search(text)
    if match:
        raise UrdfError(
            source,
            f"contains '<!{match.group(1)}' at offset {match.start()}: document type and entity "
            "declarations are not allowed in a URDF",
        )


def read_urdf_text(path: str | os.PathLike[str]) -> str:
    """Read a URDF file and reject unsafe XML.

    Raises:
        UrdfError: if the file cannot be read or declares a DOCTYPE or ENTITY.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise UrdfError(str(path), f"cannot be read ({error.strerror})") from None
    except UnicodeDecodeError:
        raise UrdfError(str(path), "is not UTF-8 text") from None
    reject_unsafe_xml(text, str(path))
    return text


@contextmanager
def _captured_c_stderr() -> Iterator[list[str]]:
    """Redirect file descriptor 2 (where urdfdom writes) into a list of lines."""
    lines: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            lines.extend(sink.read().decode("utf-8", "replace").splitlines())


def build_pinocchio_model(
    urdf_text: str, base_motion: BaseMotion | str, source: str = "<string>"
) -> pin.Model:
    """Parse URDF text into a ``pin.Model`` with zero gravity.

    Args:
        urdf_text: The URDF document.
        base_motion: ``"fixed"`` (the base link is welded to the world) or ``"attitude"`` (a
            spherical root joint named :data:`BASE_JOINT_NAME` at the base frame's origin:
            position fixed, attitude free).
        source: Name used in error messages.

    Returns:
        The model; ``model.gravity`` is set to zero (orbit).

    Raises:
        UrdfError: unsafe XML, more than :data:`hrsm.urdf_limits.MAX_URDF_LINKS` links, a
            parse failure, or any "Error" urdfdom printed.
    """
    reject_unsafe_xml(urdf_text, source)
    check_link_count(urdf_text, source)  # before urdfdom's recursive walk can overflow
    base_motion = BaseMotion(base_motion)
    with _captured_c_stderr() as messages:
        try:
            if base_motion is BaseMotion.ATTITUDE:
                model = pin.buildModelFromXML(urdf_text, pin.JointModelSpherical(), BASE_JOINT_NAME)
            else:
                model = pin.buildModelFromXML(urdf_text)
        except (RuntimeError, ValueError) as error:
            parse_error: Exception | None = error
        else:
            parse_error = None
    errors = [line.strip() for line in messages if "error" in line.lower()]
    if parse_error is not None or errors:
        detail = "; ".join(errors) if errors else str(parse_error)
        raise UrdfError(source, f"the URDF parser reported: {detail}")
    model.gravity = pin.Motion.Zero()
    return model


def validate_model(
    model: pin.Model,
    source: str = "<model>",
    expected_axes: Sequence[Sequence[float]] | np.ndarray | None = None,
) -> None:
    """Check a parsed model for what the URDF parser lets through.

    Checks: finite inertias and placements; every moving body has mass > 0 and a pseudo-inertia
    that is positive definite (so its COM inertia is physical); the arm's joints are revolute;
    when ``expected_axes`` is given, there is one revolute joint per axis with that axis.

    Args:
        model: The Pinocchio model.
        source: Name used in error messages.
        expected_axes: Joint axes the arm must have, shape (n, 3), or None.

    Raises:
        UrdfError: naming the joint or body and the offending value.
    """
    revolute_axes = []
    for joint_id in range(1, model.njoints):
        name = model.names[joint_id]
        joint = model.joints[joint_id]
        inertia = model.inertias[joint_id]
        placement = model.jointPlacements[joint_id]
        if not (np.all(np.isfinite(placement.homogeneous))):
            raise UrdfError(source, f"joint '{name}' has a non-finite origin")
        mass = float(inertia.mass)
        if not np.isfinite(mass) or mass <= 0.0:
            raise UrdfError(
                source,
                f"the body carried by joint '{name}' has mass {mass!r}: expected a finite mass "
                "> 0 (a missing or unparsable <inertial> gives mass 0)",
            )
        _check_magnitudes(source, name, mass, placement.translation, inertia)
        pseudo = inertia.toPseudoInertia().toMatrix()
        if not np.all(np.isfinite(pseudo)):
            raise UrdfError(source, f"the body carried by joint '{name}' has a non-finite inertia")
        if np.linalg.eigvalsh(0.5 * (pseudo + pseudo.T))[0] <= 0.0:
            raise UrdfError(
                source,
                f"the body carried by joint '{name}' has a non-physical inertia (its "
                "pseudo-inertia is not positive definite): "
                f"inertia about COM {np.round(inertia.inertia, 9).tolist()}",
            )
        if name == BASE_JOINT_NAME:
            continue
        shortname = joint.shortname()
        if not shortname.startswith("JointModelR"):
            raise UrdfError(
                source, f"joint '{name}' is {shortname}: expected a revolute joint in the arm"
            )
        revolute_axes.append((name, _revolute_axis(joint)))
    if expected_axes is None:
        return
    expected = np.asarray(expected_axes, dtype=float)
    if len(revolute_axes) != len(expected):
        raise UrdfError(
            source, f"has {len(revolute_axes)} revolute joints: expected {len(expected)}"
        )
    for (name, axis), wanted in zip(revolute_axes, expected, strict=True):
        if not np.allclose(axis, wanted, atol=1e-12):
            raise UrdfError(
                source, f"joint '{name}' turns about {axis.tolist()}: expected {wanted.tolist()}"
            )


def _check_magnitudes(
    source: str, name: str, mass: float, origin: np.ndarray, inertia: pin.Inertia
) -> None:
    """Bound the mass, origin, COM and inertia of the body carried by joint ``name``."""
    body = f"the body carried by joint '{name}'"
    check_magnitude(source, f"{body}: mass", mass, MAX_BODY_MASS, "kg")
    for axis, value in zip("xyz", np.asarray(origin, dtype=float), strict=True):
        check_magnitude(source, f"joint '{name}' origin {axis}", float(value), MAX_LENGTH, "m")
    for axis, value in zip("xyz", np.asarray(inertia.lever, dtype=float), strict=True):
        check_magnitude(source, f"{body}: COM {axis}", float(value), MAX_LENGTH, "m")
    largest = float(np.max(np.abs(inertia.inertia)))
    check_magnitude(source, f"{body}: inertia entry", largest, MAX_INERTIA, "kg m^2")


def _revolute_axis(joint: pin.JointModel) -> np.ndarray:
    """Unit axis of a revolute joint model (aligned RX/RY/RZ or unaligned)."""
    shortname = joint.shortname()
    aligned = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
    if shortname in aligned:
        axis = np.zeros(3)
        axis[aligned[shortname]] = 1.0
        return axis
    axis = np.asarray(joint.extract().axis, dtype=float)
    norm = float(np.linalg.norm(axis))
    if not np.isfinite(norm) or norm < 1e-12:
        raise UrdfError("<model>", f"revolute joint has axis {axis.tolist()}: expected non-zero")
    return axis
