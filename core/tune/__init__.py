"""Closed-loop tuning: studies of many configurations x seeds of sim trials, searched with Optuna.

    space.py       the search space (--param PATH=LOW:HIGH[:log] | PATH=a,b,c), checked against the config model
    objectives.py  success / mud / slope rates and path length of a configuration; the study's objectives
    evaluate.py    one configuration's trials in one process: the function every executor runs
    executors.py   the local process pool and the Ray adapter
    study.py       a study in Optuna's RDB storage: define, run (resume a killed run), read
    report.py      a study as JSON data
    storage.py     opening the storage; the study's error type
    size.py        the bounds of a study's budget and seeds
    runners.py     which run a running trial belongs to, and whether it is still alive

Optuna is imported inside the functions that use it; core/tune imports nothing of app/.
"""

from .evaluate import ConfigJob, evaluate_configuration
from .executors import RAY_INSTALL, Executor, ExecutorError, LocalPool, RayExecutor, import_ray, make_executor
from .objectives import OBJECTIVES, Metrics, TrialOutcome, metrics, rank_key, score
from .report import errors, study_report, trial_outcomes
from .size import StudySize, check_size, size_range
from .space import Dimension, SpaceError, parse_param, parse_space
from .storage import StudyError, open_storage, shown_url
from .study import (
    SAMPLERS,
    Progress,
    StudyDefinition,
    StudyRun,
    best_config,
    default_storage,
    error_text,
    list_studies,
    load_study,
)

__all__ = [
    "OBJECTIVES", "RAY_INSTALL", "SAMPLERS", "ConfigJob", "Dimension", "Executor", "ExecutorError", "LocalPool",
    "Metrics", "Progress", "RayExecutor", "SpaceError", "StudyDefinition", "StudyError", "StudyRun", "StudySize",
    "TrialOutcome", "best_config", "check_size", "default_storage", "error_text", "errors", "evaluate_configuration",
    "import_ray", "list_studies", "load_study", "make_executor", "metrics", "open_storage", "parse_param",
    "parse_space", "rank_key", "score", "shown_url", "size_range", "study_report", "trial_outcomes",
]
