"""The paper's two scenarios as data (TOML, with their claims), their loader, builder and runner."""

from hrsm.scenarios.builder import (
    ScenarioSetup,
    build_claims,
    build_metrics_spec,
    build_scenario,
)
from hrsm.scenarios.loader import (
    PACKAGED_SCENARIOS,
    load_scenario,
    packaged_scenario_path,
    parse_scenario,
)
from hrsm.scenarios.runner import (
    RunOutcome,
    compare_controllers,
    compare_scenario,
    run_scenario,
)
from hrsm.scenarios.schema import ScenarioFile
from hrsm.scenarios.wrapping import wrap_bend_angle, wrap_center_world, wrap_inradius

__all__ = [
    "PACKAGED_SCENARIOS",
    "RunOutcome",
    "ScenarioFile",
    "ScenarioSetup",
    "build_claims",
    "build_metrics_spec",
    "build_scenario",
    "compare_controllers",
    "compare_scenario",
    "load_scenario",
    "packaged_scenario_path",
    "parse_scenario",
    "run_scenario",
    "wrap_bend_angle",
    "wrap_center_world",
    "wrap_inradius",
]
