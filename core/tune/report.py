"""A study as JSON data: every configuration with its values, state and metrics, and the best one.

    {"study": NAME, "storage": URL (password hidden),
     "configurations": [{"number", "params": {path: value}, "state", "success_rate", "mud_rate", "slope_rate",
                         "path_m", "profile": {part: s} (its trials' wall time by part, core/sim/profile.py)}, ...],
     "best": {...} or null}

state is Optuna's ("complete", "fail", "running") or "interrupted": a configuration whose run ended before it
finished (core/tune/study.py runs it again); enqueued trials not yet started are not listed. Metrics are null
until a configuration completes; best is the completed configuration first by core/tune/objectives.py's rank_key
(success, then path).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .objectives import Metrics, rank_key
from .runners import runner_alive
from .storage import shown_url

METRIC_KEYS = ("success_rate", "mud_rate", "slope_rate", "path_m")


def interrupted_numbers(trials: Sequence[Any]) -> set[int]:
    """The numbers of trials another trial runs again (its user_attrs["resumes"])."""
    return {int(t.user_attrs["resumes"]) for t in trials if "resumes" in t.user_attrs}


def trial_state(trial: Any, interrupted: set[int]) -> str:
    """A trial's state as the report names it."""
    name = trial.state.name.lower()
    if trial.number in interrupted or (name == "running" and not runner_alive(trial.user_attrs.get("runner"))):
        return "interrupted"
    return name


def trial_metrics(trial: Any) -> Metrics | None:
    """The metrics a completed trial keeps, None for any other."""
    data = trial.user_attrs.get("metrics")
    if trial.state.name != "COMPLETE" or not isinstance(data, dict):
        return None
    return Metrics(**data)


def configuration(trial: Any, interrupted: set[int]) -> dict[str, Any]:
    """One configuration of the report."""
    m = trial_metrics(trial)
    row: dict[str, Any] = {"number": trial.number, "params": dict(trial.params),
                           "state": trial_state(trial, interrupted)}
    row.update({key: None if m is None else getattr(m, key) for key in METRIC_KEYS})
    row["profile"] = trial.user_attrs.get("profile")     # None until it completes (or from an older run)
    return row


def study_report(study: Any, storage: str) -> dict[str, Any]:
    """The study's report (see the module doc)."""
    every = study.get_trials(deepcopy=False)
    interrupted = interrupted_numbers(every)
    trials = [t for t in every if t.state.name != "WAITING"]      # enqueued, not started: no configuration yet
    rows = [configuration(t, interrupted) for t in trials]
    scored = [(rank_key(m), row) for t, row in zip(trials, rows, strict=True) if (m := trial_metrics(t)) is not None]
    best = min(scored, key=lambda pair: (pair[0], pair[1]["number"]))[1] if scored else None
    return {"study": study.study_name, "storage": shown_url(storage), "configurations": rows, "best": best}


def errors(study: Any) -> dict[int, str]:
    """{number: error} of the configurations that failed with an error."""
    return {t.number: str(t.user_attrs["error"]) for t in study.get_trials(deepcopy=False) if "error" in t.user_attrs}


def trial_outcomes(study: Any, number: int) -> list[dict[str, Any]]:
    """The trial outcomes configuration `number` keeps (TrialOutcome.to_dict, in its trials' order); [] when it did not
    complete."""
    trial = next((t for t in study.get_trials(deepcopy=False) if t.number == number), None)
    return [] if trial is None else list(trial.user_attrs.get("outcomes", []))
