"""API errors: every refusal is a 4xx JSON body {"detail": one line, "errors": [{"field", "message", "allowed"}]}.

Config problems name the dotted parameter and its allowed range (from the config model's ParamSpec); request
problems (query, body shape) name the parameter FastAPI validated.
"""

from __future__ import annotations

import logging
from functools import cache
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Route

from core.config import ParamSpec, iter_params
from core.errors import ConfigError, SourceError, VGNavError

log = logging.getLogger(__name__)


class FieldError(BaseModel):
    """One problem: the field (dotted path or request parameter), what is wrong, what is allowed."""

    field: str
    message: str
    allowed: str | None = None


class ErrorOut(BaseModel):
    """The body of every 4xx answer."""

    detail: str
    errors: list[FieldError] = []


class ApiError(Exception):
    """A refusal with a status and the problems it names."""

    def __init__(self, status: int, detail: str, errors: list[FieldError] | None = None) -> None:
        super().__init__(detail)
        self.status, self.detail, self.errors = status, detail, errors or []


@cache
def _specs() -> dict[str, ParamSpec]:
    return {spec.path: spec for spec in iter_params()}


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _allowed(path: str) -> str | None:
    spec = _specs().get(path)
    if spec is None:
        return None
    if spec.range_text():
        return spec.range_text()
    if spec.choices:
        return ", ".join(map(str, spec.choices))
    return None


def _field_error(err: dict[str, Any], drop: int = 0) -> FieldError:
    loc = [str(p) for p in err.get("loc", ())][drop:]
    path = ".".join(loc) or "body"
    if err.get("type") == "extra_forbidden":
        return FieldError(field=path, message=f"{path}: unknown parameter")
    allowed = _allowed(path)
    text = f"{path}: {err.get('msg', 'invalid')}"
    if "input" in err and err.get("type") != "missing":
        text = f"{path} = {_short(err['input'])}: {err.get('msg', 'invalid')}"
    if allowed:
        text += f" (allowed {'range ' if _specs()[path].range_text() else ''}{allowed})"
    return FieldError(field=path, message=text, allowed=allowed)


def config_validation_error(exc: ValidationError, *, source: str = "config") -> ApiError:
    """A 422 naming every invalid parameter of a config body with its allowed range."""
    errors = [_field_error(e) for e in exc.errors()]
    return ApiError(422, f"{source}: " + "; ".join(e.message for e in errors), errors)


def _text(value: str) -> str:
    """`value` as valid UTF-8 (lone surrogates, e.g. from a YAML escape, shown as \\udXXX escapes)."""
    return value.encode("utf-8", "backslashreplace").decode("utf-8")


def _json(status: int, detail: str, errors: list[FieldError], headers: dict[str, str] | None = None) -> JSONResponse:
    errors = [FieldError(field=_text(e.field), message=_text(e.message), allowed=e.allowed) for e in errors]
    body = ErrorOut(detail=_text(detail), errors=errors).model_dump(mode="json")
    return JSONResponse(body, status_code=status, headers=headers)


def install_error_handlers(app: FastAPI) -> None:
    """Answer validation errors, user errors and HTTP errors as ErrorOut bodies."""

    @app.exception_handler(RequestValidationError)
    async def _validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = []
        for err in exc.errors():
            loc = err.get("loc", ())
            drop = 1 if loc and loc[0] in ("query", "body", "path", "header", "cookie") else 0
            errors.append(_field_error(dict(err), drop))
        return _json(422, "; ".join(e.message for e in errors) or "invalid request", errors)

    @app.exception_handler(ApiError)
    async def _api(_: Request, exc: ApiError) -> JSONResponse:
        return _json(exc.status, exc.detail, exc.errors)

    @app.exception_handler(ConfigError)
    async def _config(_: Request, exc: ConfigError) -> JSONResponse:
        return _json(422, str(exc), [])

    @app.exception_handler(SourceError)
    async def _source(_: Request, exc: SourceError) -> JSONResponse:
        return _json(422, str(exc), [FieldError(field="path", message=str(exc))] if exc.path else [])

    @app.exception_handler(VGNavError)
    async def _user(_: Request, exc: VGNavError) -> JSONResponse:
        return _json(422, str(exc), [])

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        headers = dict(getattr(exc, "headers", None) or {})
        if exc.status_code == 405:
            headers["Allow"] = ", ".join(_allowed_methods(request))
            return _json(405, f"{request.method} is not allowed on {request.url.path} (allowed: "
                              f"{headers['Allow']})", [FieldError(field="method", message="method not allowed")],
                         headers=headers)
        return _json(exc.status_code, str(exc.detail), [], headers=headers or None)


def _allowed_methods(request: Request) -> list[str]:
    """Every method some route of the app serves at this path (Starlette's own Allow lists only one route's)."""
    methods: set[str] = set()
    for route in request.app.routes:
        if isinstance(route, Route) and route.path_regex.match(request.url.path):
            methods.update(route.methods or ())
    return sorted(methods)
