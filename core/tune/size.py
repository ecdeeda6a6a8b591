"""How large a study may be: its budget of configurations and its seeds per configuration, as ranges in the config
model's style. The CLI, the REST schema and the Tune tab all read these fields (default, bounds, help)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from .storage import StudyError


class StudySize(BaseModel):
    """The size of a study: configurations in all and trials per configuration and scenario."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    budget: int = Field(20, ge=1, le=10_000,
                        description="Configurations to run in all, resumed runs included.")
    seeds: int = Field(3, ge=1, le=1_000,
                       description="Sim trials per configuration and scenario, seeds (seed, 0..K-1).")


def size_range(name: str) -> tuple[int, int]:
    """(lowest, highest) allowed value of a StudySize field ('budget' or 'seeds')."""
    info = StudySize.model_fields[name]
    low = next(m.ge for m in info.metadata if getattr(m, "ge", None) is not None)
    high = next(m.le for m in info.metadata if getattr(m, "le", None) is not None)
    return int(low), int(high)


def check_size(name: str, value: int) -> int:
    """`value` when it lies in the field's range; StudyError naming the option and its range otherwise."""
    low, high = size_range(name)
    if not low <= value <= high:
        raise StudyError(f"--{name} must be between {low} and {high}, not {value}")
    return value
