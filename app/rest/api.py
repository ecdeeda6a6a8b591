"""The REST API over the one shared Session (FastAPI): config, frames, result, fit, export/import, upload, health.

    app = create_app(session, token=None, data_dir="data", viser_port=8081)   # uvicorn.run(app, ...)

The API and the viser scene change the same Session, so a PUT here shows in the scene and a slider move shows
here. Every refusal is a 4xx with a message naming the field (and, for parameters, the allowed range); see
app/rest/errors.py. Security (token, Host, cross-site) is app/rest/guard.py; uploads app/rest/upload.py; the
viser page and websocket forwarding app/rest/proxy.py. Docs: /docs (a local page, nothing fetched from outside),
/openapi.json.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import Annotated, Any

from fastapi import FastAPI, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import FileResponse, PlainTextResponse, Response
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, Field, ValidationError

from core.config import Config, flatten, merge
from core.export import Format, import_config
from core.export import export_config as export_text

from ..results_json import ResultOut
from ..session import AutosaveError, Session
from . import routes_data, routes_live, routes_presets, routes_tune
from .context import Api, HealthOut
from .errors import ApiError, ErrorOut, FieldError, config_validation_error, install_error_handlers
from .guard import LOOPBACK_HOSTS, Guard
from .upload import DEFAULT_UPLOAD_LIMIT

FRONTEND = Path(__file__).resolve().parents[2] / "frontend_static"
MAX_JSON_BYTES = 1 << 20
# The dashboard and docs load only their own files: scripts, styles, frames and requests from this origin.
PAGE_HEADERS = {"Content-Security-Policy": "default-src 'self'; img-src 'self' data:; object-src 'none'; "
                                           "base-uri 'none'; frame-ancestors 'self'",
                "X-Content-Type-Options": "nosniff", "Referrer-Policy": "no-referrer"}
ERRORS: dict[int | str, dict[str, Any]] = {code: {"model": ErrorOut}
                                           for code in (400, 401, 403, 404, 409, 413, 422, 507)}
CONFIG_BODY = {"requestBody": {"required": True, "content": {
    "application/json": {"schema": {"$ref": "#/components/schemas/Config"}}}}}


class YamlResponse(PlainTextResponse):
    """A YAML text download."""

    media_type = "application/x-yaml"


class ConfigUpdate(BaseModel):
    """The config after a change and the generation whose result will show it."""

    generation: int
    config: Config


class ResultEnvelope(BaseModel):
    """The last good result, the generation it belongs to, and whether a newer one is being computed."""

    generation: int
    done_generation: int
    pending: bool
    error: str | None
    result: ResultOut | None


class FitOut(BaseModel):
    """The fit's ELBO (nats) before and after, every iterate, and the kernel values applied to geometry.kernel."""

    elbo_before: float
    elbo_after: float
    history: list[float]
    applied: dict[str, float]
    notes: list[str] = Field(description="values clipped to their ranges, what was not kept")
    generation: int


class ImportOut(BaseModel):
    """What an imported parameter file set."""

    format: str
    set: list[str]
    missing: dict[str, str]
    ignored_keys: list[str]
    generation: int


class UndoOut(BaseModel):
    """Whether undo/redo changed the config, and the generation."""

    changed: bool
    generation: int


async def read_body(request: Request, *, limit: int = MAX_JSON_BYTES) -> bytes:
    """The raw request body (at most `limit` bytes, else ApiError 413)."""
    declared = request.headers.get("content-length")
    if declared and declared.isdigit() and int(declared) > limit:
        raise ApiError(413, f"body of {declared} bytes is over the limit of {limit} bytes")
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise ApiError(413, f"body is over the limit of {limit} bytes")
        chunks.append(chunk)
    return b"".join(chunks)


async def read_json(request: Request) -> Any:
    """The request's JSON body, or ApiError naming the problem."""
    raw = await read_body(request)
    try:
        return json.loads(raw)
    except (ValueError, RecursionError) as exc:
        raise ApiError(400, f"body: not valid JSON ({str(exc)[:120]})",
                       [FieldError(field="body", message="not valid JSON")]) from None


def validate_config(data: Any) -> Config:
    """A Config from a JSON object, or a 422 naming every invalid parameter with its allowed range.

    Strict JSON types: "0.7" is not a number and 1 is not a boolean here (the schema says so)."""
    if not isinstance(data, dict):
        raise ApiError(422, f"body: expected an object of config sections, got {type(data).__name__}",
                       [FieldError(field="body", message="expected an object")])
    try:
        return Config.model_validate_json(json.dumps(data), strict=True)
    except ValidationError as exc:
        raise config_validation_error(exc) from None


def _config_routes(app: FastAPI, api: Api) -> None:
    session = api.session

    @app.get("/api/config", response_model=Config, tags=["config"])
    def get_config() -> Config:
        """The current config (every parameter, nested by section)."""
        return session.config

    @app.get("/api/config/schema", tags=["config"])
    def get_config_schema() -> dict[str, Any]:
        """The config's JSON schema: ranges (minimum/maximum), units (`unit`), help (`description`), ROS 1 keys."""
        return Config.model_json_schema()

    @app.put("/api/config", response_model=ConfigUpdate, openapi_extra=CONFIG_BODY, tags=["config"])
    async def put_config(request: Request) -> ConfigUpdate:
        """Replace the whole config (sections left out take the reference defaults); all or nothing."""
        config = validate_config(await read_json(request))
        generation = await run_in_threadpool(session.set_config, config)
        return ConfigUpdate(generation=generation, config=session.config)

    @app.patch("/api/config", response_model=ConfigUpdate, openapi_extra=CONFIG_BODY,
               responses={503: {"model": ErrorOut, "description": "the state dir cannot take the autosave"}},
               tags=["config"])
    async def patch_config(request: Request) -> ConfigUpdate:
        """Change some parameters: a partial object of the config's nested shape, e.g. {"planner": {"k_nav": 0.7}}."""
        patch = await read_json(request)
        if not isinstance(patch, dict):
            raise ApiError(422, f"body: expected an object of config sections, got {type(patch).__name__}",
                           [FieldError(field="body", message="expected an object")])
        current = session.config.model_dump()
        validate_config(merge(current, patch))          # names every problem against the current config
        try:
            generation = await run_in_threadpool(session.update, flatten(patch))
        except AutosaveError as exc:                      # rolled back: memory and disk hold the old config
            raise ApiError(503, str(exc), [FieldError(field="state_dir", message=str(exc))]) from None
        return ConfigUpdate(generation=generation, config=session.config)

    @app.post("/api/config/undo", response_model=UndoOut, tags=["config"])
    def undo() -> UndoOut:
        """Go back one config change."""
        changed = session.undo()
        return UndoOut(changed=changed, generation=session.generation)

    @app.post("/api/config/redo", response_model=UndoOut, tags=["config"])
    def redo() -> UndoOut:
        """Re-apply an undone config change."""
        changed = session.redo()
        return UndoOut(changed=changed, generation=session.generation)


def _result_routes(app: FastAPI, api: Api) -> None:
    session = api.session

    @app.get("/api/result", response_model=ResultEnvelope, tags=["result"])
    def get_result(
            surfaces: Annotated[bool, Query(description="add the predicted surfaces as arrays")] = False,
            wait: Annotated[bool, Query(description="wait for the newest generation's run to finish")] = False,
            generation: Annotated[int | None, Query(ge=0, description="wait until this generation has run")] = None,
            timeout: Annotated[float, Query(ge=0.0, le=120.0, description="longest wait, s")] = 30.0) -> Response:
        """The current frame's LNPs, costs, selection, command and timings (the last good result)."""
        target = session.generation if wait else generation
        if target is not None:
            with contextlib.suppress(TimeoutError):              # answered with pending = true
                session.wait(min(target, session.generation), timeout=timeout)
        update = session.wait(0, timeout=0)
        result, error = update.result, update.error
        head = {"generation": update.generation, "done_generation": update.generation,
                "pending": session.generation > update.generation, "error": error}
        body = json.dumps(head, separators=(",", ":"))[:-1].encode()
        body += b',"result":' + (api.result_bytes(result, surfaces) if result is not None else b"null") + b"}"
        return Response(body, media_type="application/json")

    @app.post("/api/fit", response_model=FitOut, tags=["result"])
    def fit() -> FitOut:
        """ELBO fit of the G-SGP's kernel on the current frame with the config's geometry.fit settings (change
        them with PATCH /api/config first); the fitted values become geometry.kernel, one undoable change."""
        if not api.fit_lock.acquire(blocking=False):
            raise ApiError(409, "a fit is running already")
        try:
            report = session.fit_g_hyperparameters()
        finally:
            api.fit_lock.release()
        return FitOut(elbo_before=report.elbo_before, elbo_after=report.elbo_after, history=report.history,
                      applied=report.changes, notes=report.notes, generation=session.generation)


def _exchange_routes(app: FastAPI, api: Api) -> None:
    session = api.session

    @app.get("/api/export", tags=["export"], response_model=None, responses={200: {"content": {
        "application/x-yaml": {"schema": {"type": "object", "description": "the parameter file (a YAML mapping)"}}}}})
    def export(format: Annotated[Format, Query(description="ros1, ros2, reconfigure or config")],
               node: Annotated[str, Query(min_length=1, max_length=200, description="ROS 2 node name")] = "vg_nav",
               ) -> Response:
        """The current config as a robot parameter file (a download)."""
        exported = export_text(session.config, format, node=node)
        name = {"ros1": "vg_nav.yaml", "ros2": f"{node}_params.yaml", "reconfigure": "segmenter_dynparam.yaml",
                "config": "vgnav_config.yaml"}[format]
        safe = "".join(c if c.isalnum() or c in "._-" else "_" for c in name)
        return YamlResponse(exported.text, headers={"Content-Disposition": f'attachment; filename="{safe}"'})

    @app.post("/api/import", response_model=ImportOut, tags=["export"],
              openapi_extra={"requestBody": {"required": True, "content": {
                  "application/x-yaml": {"schema": {"type": "object", "description": "a YAML mapping"}},
                  "text/plain": {"schema": {"type": "string", "description": "the file's YAML text"}}}}})
    async def import_file(request: Request,
                          format: Annotated[Format | None, Query(description="default: detected")] = None,
                          node: Annotated[str | None, Query(min_length=1, max_length=200)] = None,
                          filename: Annotated[str, Query(max_length=200)] = "upload") -> ImportOut:
        """Apply a robot parameter file (ROS 1, ROS 2, dynparam dump, our config YAML) to the current config;
        the whole file is validated first and nothing is applied when any value is wrong."""
        raw = await read_body(request)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ApiError(422, f"{filename}: not a text file (not UTF-8)",
                           [FieldError(field="body", message="not UTF-8")]) from None
        imported = await run_in_threadpool(lambda: import_config(text, fmt=format, base=session.config, node=node,
                                                                 source=filename))
        generation = await run_in_threadpool(session.set_config, imported.config)
        return ImportOut(format=imported.format, set=list(imported.set_paths), missing=dict(imported.missing),
                         ignored_keys=list(imported.ignored_keys), generation=generation)


def create_app(session: Session, *, token: str | None = None, data_dir: str | Path = "data",
               cors_origins: tuple[str, ...] | list[str] = (), upload_limit_bytes: int = DEFAULT_UPLOAD_LIMIT,
               viser_port: int | None = None, allowed_hosts: tuple[str, ...] = LOOPBACK_HOSTS,
               tune_storage: str | None = None) -> FastAPI:
    """The FastAPI app over `session`: API under /api, dashboard at /, docs at /docs, viser under /scene/.

    Tuning studies go to `tune_storage` or SQLite files in STATE_DIR/tune (without a state dir: DATA_DIR/.tune)."""
    data = Path(data_dir)
    data.mkdir(parents=True, exist_ok=True)
    app = FastAPI(title="VG-Nav Workbench API", version="1", docs_url=None, redoc_url=None, responses=ERRORS,
                  description="The VG-Nav Workbench session over HTTP. Errors: 4xx with {detail, errors[]}.")
    api = Api(session, data_dir=data, upload_limit=upload_limit_bytes, scene=viser_port is not None)
    app.state.api = api
    install_error_handlers(app)

    @app.get("/api/health", response_model=HealthOut, tags=["session"])
    def health() -> HealthOut:
        """Server and session state: generation, busy, last error, source and frame."""
        return api.health()

    _config_routes(app, api)
    _result_routes(app, api)
    _exchange_routes(app, api)
    routes_data.add_routes(app, api)
    routes_live.add_routes(app, api)
    routes_presets.add_routes(app, api)
    state_dir = getattr(session, "state_dir", None)
    tune_dir = Path(state_dir) / "tune" if state_dir is not None else data / ".tune"
    routes_tune.add_routes(app, api, routes_tune.TuneService(tune_dir, tune_storage))
    if viser_port is not None:
        from .proxy import add_scene_proxy

        add_scene_proxy(app, viser_port, token=token)

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(FRONTEND / "index.html", headers=PAGE_HEADERS)

    @app.get("/docs", include_in_schema=False)
    def docs() -> FileResponse:
        return FileResponse(FRONTEND / "docs.html", headers=PAGE_HEADERS)

    app.mount("/static", StaticFiles(directory=FRONTEND), name="static")
    app.add_middleware(Guard, token=token, allowed_hosts=allowed_hosts, trusted_origins=cors_origins)
    if cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=list(cors_origins), allow_credentials=True,
                           allow_methods=["GET", "PUT", "PATCH", "POST", "DELETE"], allow_headers=["Authorization",
                                                                                         "Content-Type"])
    return app
