"""API routes for tuning studies: start one over the session's config, read it, cancel it (core/tune).

    POST   /api/tune            start (or resume) a study in the background: 202 and its report
    GET    /api/tune/{study}    the study's report, running or not
    DELETE /api/tune/{study}    cancel the running study: the configurations in flight are ended (a later POST of
                                the same study runs them again); its report

Reports have the shape of `vgnav tune --json`. One study runs at a time (409 for a second). Storage from the
network is confined: a SQLite file by name inside the server's tune folder (STATE_DIR/tune), or the storage the
server was configured with; a world file must lie in the data folder (app/source_paths.py's rule). Ray is not
offered here: a cluster address from the network is not something the server dials.
"""

from __future__ import annotations

import re
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from fastapi import FastAPI, Query
from fastapi import Path as PathParam
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field

from core.config import merge
from core.sim.world import STUDY_SCENARIO
from core.threads import usable_cores
from core.tune.size import StudySize, size_range

from ..source_paths import confine_source, world_file_rule
from ..tune_jobs import BackgroundStudy
from .context import Api
from .errors import ApiError, FieldError

NAME = r"^[A-Za-z0-9][A-Za-z0-9_.+-]{0,99}$"
DB_FILE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,99}\.(db|sqlite|sqlite3)$")
RUNNING_HEADER = "X-Tune-Running"


def _size_field(name: str) -> Any:
    """A StudySize field (default, range, help) as a request field."""
    low, high = size_range(name)
    info = StudySize.model_fields[name]
    return Field(info.default, ge=low, le=high, description=info.description)


class TuneStart(BaseModel):
    """A study to start over the session's current config (or resume: the same definition and name)."""

    model_config = {"extra": "forbid"}
    scenarios: list[Annotated[str, Field(min_length=1, max_length=100)]] = Field(
        [STUDY_SCENARIO], min_length=1, max_length=20, description="start/goal scenarios of the world")
    mode: Literal["G", "V", "VG"] = "VG"
    params: list[Annotated[str, Field(min_length=1, max_length=300)]] = Field(
        max_length=50, description="searched parameters as the CLI's --param: PATH=LOW:HIGH[:log] or PATH=a,b,c")
    budget: int = _size_field("budget")
    seeds: int = _size_field("seeds")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="base seed")
    sampler: Literal["grid", "random", "tpe"] = "tpe"
    objectives: Literal["success", "pareto"] = "success"
    workers: int | None = Field(None, ge=1, le=256, description="processes (default and at most: the usable cores)")
    storage: str | None = Field(None, max_length=300, description="a SQLite file name in the tune folder, or the "
                                                                  "server's configured storage (default)")
    study: str | None = Field(None, pattern=NAME, description="study name (default: made from the definition)")
    world: str | None = Field(None, max_length=1024, description="a world file in the data folder (default: the "
                                                                  "shipped world holding the first scenario)")
    config: dict[str, Any] | None = Field(None, description="changes over the session's config (nested shape)")


class ConfigurationOut(BaseModel):
    """One configuration of a study."""

    number: int
    params: dict[str, Any]
    state: str = Field(description="complete, fail, running or interrupted")
    success_rate: float | None
    mud_rate: float | None
    slope_rate: float | None
    path_m: float | None = Field(description="mean path of the successful trials, m")
    profile: dict[str, float] | None = Field(
        None, description="its trials' wall time by part, s (start-up, rendering, physics, engine stages)")


class TuneOut(BaseModel):
    """A study: every configuration and the best one (the shape of `vgnav tune --json`)."""

    study: str
    storage: str
    configurations: list[ConfigurationOut]
    best: ConfigurationOut | None


@dataclass
class TuneService:
    """The server's studies: where their storage may be, the one running now."""

    folder: Path
    configured: str | None = None
    lock: threading.Lock = field(default_factory=threading.Lock)
    running: dict[str, BackgroundStudy] = field(default_factory=dict)

    def storage(self, given: str | None) -> str:
        """The storage URL a request may use (ApiError 422 for any other)."""
        from core.tune import default_storage

        if given is None or (self.configured is not None and given == self.configured):
            return self.configured or default_storage(self.folder)
        name = given.removeprefix(f"sqlite:///{self.folder.absolute()}/")
        if not DB_FILE.match(name):
            message = ("storage: only a SQLite file name in the server's tune folder (e.g. study.db) or the "
                       "server's configured storage")
            raise ApiError(422, message, [FieldError(field="storage", message=message)])
        self.folder.mkdir(parents=True, exist_ok=True)
        return f"sqlite:///{self.folder.absolute() / name}"

    def refuse_if_busy(self, *, locked: bool = False) -> None:
        """ApiError 409 when a study is running (`locked`: the caller holds self.lock)."""
        if not locked:
            with self.lock:
                return self.refuse_if_busy(locked=True)
        busy = [name for name, entry in self.running.items() if entry.alive()]
        if busy:
            raise ApiError(409, f"study {busy[0]!r} is running: cancel it first (DELETE /api/tune/{busy[0]})")
        return None

    def active(self, name: str) -> BackgroundStudy | None:
        """The running study of that name, if it is running."""
        with self.lock:
            entry = self.running.get(name)
        return entry if entry is not None and entry.alive() else None


def _start(api: Api, service: TuneService, body: TuneStart) -> tuple[str, dict[str, Any]]:
    from core.config import Config, config_from_dict
    from core.sim.files import any_file
    from core.sim.world import load_world, shipped_world_for, world_record
    from core.tune import LocalPool, StudyDefinition, StudyRun, parse_space, study_report

    base: Config = api.session.config
    if body.config:
        base = config_from_dict(merge(base.model_dump(), body.config), source="config")
    world_path = confine_source(body.world, api.data_dir) if body.world else shipped_world_for(body.scenarios[0])
    definition = StudyDefinition(scenarios=tuple(body.scenarios), mode=body.mode, space=parse_space(body.params),
                                 seeds=body.seeds, config=base, sampler=body.sampler, objectives=body.objectives,
                                 seed=body.seed, world=str(world_path) if body.world else world_record(world_path))
    storage = service.storage(body.storage)
    service.refuse_if_busy()                    # before the world loads: a refused request reads no file
    rule = world_file_rule(api.data_dir) if body.world else any_file     # the shipped worlds name no file
    world = load_world(world_path, files=rule)
    with service.lock:
        service.refuse_if_busy(locked=True)     # another request may have started one meanwhile
        study_run = StudyRun(definition, world, storage=storage, budget=body.budget, name=body.study)
        workers = min(body.workers or usable_cores(), usable_cores())
        service.running[study_run.name] = BackgroundStudy(study_run, LocalPool(workers)).start()
    return study_run.name, study_report(study_run.study, storage)


def _read(service: TuneService, name: str, storage: str | None) -> dict[str, Any]:
    from core.tune import StudyError, load_study, study_report

    entry = service.active(name)
    if entry is not None:
        return study_report(entry.run.study, entry.run.storage_url)
    url = service.storage(storage)
    try:
        study, _ = load_study(url, name)
    except StudyError as exc:
        raise ApiError(404, str(exc), [FieldError(field="study", message=str(exc))]) from None
    return study_report(study, url)


def _answer(report: dict[str, Any], running: bool, status: int = 200) -> JSONResponse:
    body = TuneOut.model_validate(report).model_dump(mode="json")
    return JSONResponse(body, status_code=status, headers={RUNNING_HEADER: "true" if running else "false"})


def add_routes(app: FastAPI, api: Api, service: TuneService) -> None:
    """Add the tune routes over `service`."""
    responses: dict[int | str, dict[str, Any]] = {200: {"headers": {RUNNING_HEADER: {
        "description": "whether the study is running now", "schema": {"type": "string"}}}}}

    @app.post("/api/tune", response_model=TuneOut, status_code=202, tags=["tune"], responses=responses)
    async def start_study(body: TuneStart) -> JSONResponse:
        """Start (or resume) a study over the session's config in the background; poll GET /api/tune/{study}."""
        _, report = await run_in_threadpool(_start, api, service, body)
        return _answer(report, True, 202)

    @app.get("/api/tune/{study}", response_model=TuneOut, tags=["tune"], responses=responses)
    async def get_study(study: Annotated[str, PathParam(pattern=NAME)],
                        storage: Annotated[str | None, Query(max_length=300)] = None) -> JSONResponse:
        """The study's configurations and best one (running or not)."""
        report = await run_in_threadpool(_read, service, study, storage)
        return _answer(report, service.active(study) is not None)

    @app.delete("/api/tune/{study}", response_model=TuneOut, tags=["tune"], responses=responses)
    async def cancel_study(study: Annotated[str, PathParam(pattern=NAME)]) -> JSONResponse:
        """Cancel the running study: configurations in flight end and count as interrupted; its report."""
        entry = service.active(study)
        if entry is None:
            raise ApiError(409, f"study {study!r} is not running", [FieldError(field="study",
                                                                               message=f"{study!r} is not running")])
        await run_in_threadpool(entry.stop, 60)
        return _answer(await run_in_threadpool(_read, service, study, None), service.active(study) is not None)
