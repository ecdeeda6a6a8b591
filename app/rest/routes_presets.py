"""API routes for the built-in presets (`core.presets`): list them, apply one to the session's config.

Applying a preset sets the method's procedure options to the preset's values and keeps every other value, as
`--preset NAME` on the command line and the Presets panel's built-in entries do; it is one undoable change.
The preset names in the schema (an enum) come from the same registry.
"""

from __future__ import annotations

from enum import Enum
from typing import Any

from fastapi import FastAPI
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, Field

from core.config import Config
from core.errors import ConfigError
from core.presets import PRESETS, apply_preset, matching_preset, procedure_diff

from ..session import AutosaveError
from .context import Api
from .errors import ApiError, FieldError

PresetName = Enum("PresetName", {name: name for name in PRESETS}, type=str)   # the registry's names, for the schema


class PresetOut(BaseModel):
    """One built-in preset: its name, one line of help and its changes over the reference defaults."""

    name: str
    help: str
    changes: dict[str, Any] = Field(description="dotted path -> value over the reference defaults")


class PresetsOut(BaseModel):
    """The built-in presets and which one the current config's procedure follows."""

    presets: list[PresetOut]
    current: str | None = Field(description="the preset whose procedure the config follows; null: none")
    differs_from_reference: dict[str, list[Any]] = Field(
        description="procedure options where the config is not the node's: path -> [node's value, current]")


class PresetApplied(BaseModel):
    """The config after applying a preset, and the generation whose result will show it."""

    preset: str
    generation: int
    config: Config


def add_routes(app: FastAPI, api: Api) -> None:
    """Add GET /api/presets and POST /api/presets/{name}."""
    session = api.session

    @app.get("/api/presets", response_model=PresetsOut, tags=["config"])
    def presets() -> PresetsOut:
        """The built-in presets (the default, reference, first) and the current config's procedure."""
        config = session.config
        return PresetsOut(presets=[PresetOut(name=p.name, help=p.help, changes=p.changes) for p in PRESETS.values()],
                          current=matching_preset(config),
                          differs_from_reference={k: list(v) for k, v in procedure_diff(config).items()})

    @app.post("/api/presets/{name}", response_model=PresetApplied, tags=["config"])
    async def apply(name: PresetName) -> PresetApplied:
        """Set the config's procedure options to preset `name`'s (every other value kept); one undoable change."""
        try:
            config = apply_preset(session.config, name.value)
        except ConfigError as exc:
            raise ApiError(422, str(exc), [FieldError(field="name", message=str(exc))]) from None
        try:
            generation = await run_in_threadpool(session.set_config, config)
        except AutosaveError as exc:
            raise ApiError(503, str(exc), [FieldError(field="state_dir", message=str(exc))]) from None
        return PresetApplied(preset=name.value, generation=generation, config=session.config)
