"""The grass-mud simulator: world, meshes, ray-cast sensors, a Jackal, the closed loop, trials and reports.

    from core.sim import Simulator
    sim = Simulator(scenario="paper_hsg")     # the shipped grass-mud world, Config() defaults
    frame = sim.reset(seed=0)                 # a Frame, as the loaders give
    frame = sim.step((0.5, 0.0))              # one control period of simulated time under (v m/s, w rad/s)

    from core.sim import load_world, run_trials, trial_specs, summarize, format_table
    world = load_world()
    results = run_trials(trial_specs(world, mode="all", scenario="paper_hsg", trials=15, seed=0), world, Config())
    print(format_table(summarize(results), world))
"""

from . import gazebo  # noqa: F401  (registers the SDF world format with world.py's load_world)
from .loop import ClosedLoop, Step
from .simulator import Simulator
from .table import claims, format_table, summarize
from .trials import TABLE_ROWS, TrialResult, TrialSpec, recorded_trial, run_trial, run_trials, trial_specs
from .world import DEFAULT_WORLD, STUDY_SCENARIO, STUDY_WORLD, World, load_world, shipped_world_for, world_from_dict

__all__ = [
    "DEFAULT_WORLD", "STUDY_SCENARIO", "STUDY_WORLD", "TABLE_ROWS", "ClosedLoop", "Simulator", "Step", "TrialResult",
    "TrialSpec", "World", "claims", "format_table", "load_world", "recorded_trial", "run_trial", "run_trials",
    "shipped_world_for", "summarize", "trial_specs", "world_from_dict",
]
