"""Build the paper's controller (eq. 64) of a scenario from its ``[controller]`` section.

The section's tables are already the controller's configurations (validated straight into
:class:`~hrsm.control.paper_config.SegmentConfig` and the others, see
:mod:`hrsm.scenarios.schema`); this module adds the planned motion and the impedance switch
and builds the controller.
"""

from __future__ import annotations

from hrsm.control import JointVelocityProfile, PaperController, PaperControllerConfig
from hrsm.model import Robot
from hrsm.scenarios.context import BuildContext
from hrsm.scenarios.schema import ControllerSection

__all__ = ["build_paper_controller"]


def build_paper_controller(
    context: BuildContext,
    section: ControllerSection,
    robot: Robot,
    reference: JointVelocityProfile,
    impedance: bool,
) -> PaperController:
    """The paper's controller (eq. 64) of ``[controller]``.

    Args:
        context: The file's name (for errors).
        section: The validated ``[controller]``.
        robot: The arm.
        reference: The file's planned joint motion (``[reference]``).
        impedance: Whether the impedance is on (the file's, or ``--no-impedance``).

    Raises:
        ScenarioError: a value the model rejects, naming the key.
    """
    if not section.segments:
        raise context.error(
            "controller.segments", "the paper controller needs [[controller.segments]]"
        )
    with context.key("controller"):
        config = PaperControllerConfig(
            reference=reference,
            segments=tuple(section.segments),
            impedance=impedance,
            object_transport=section.transport,
            avoidance=section.avoidance,
            self_collision=section.self_collision,
            attitude=section.attitude,
            bias_compensation=section.bias_compensation,
            corrected_position=section.corrected_position,
            force_before_contact=section.force_before_contact,
            force_control=section.force_control,
            projector_mass=section.projector_mass,
            log_decoupling=section.log_decoupling,
        )
        return PaperController(robot, config)
