"""The API's front door: token check, Host check and cross-site refusal, for HTTP and websocket alike.

- With a token (exposed server), every request must carry it: `Authorization: Bearer TOKEN`, the `vgnav_token`
  cookie, or `?token=TOKEN`. A page opened with `?token=` gets the cookie (HttpOnly, SameSite=Strict) and is
  redirected to the same URL without it, so the dashboard, its iframe and the scene's websocket carry it. Missing
  or wrong: 401 (a websocket upgrade is refused with 401 before it is accepted).
- Without a token (loopback server), the Host header must name a loopback address: a web page that rebinds its
  DNS name to 127.0.0.1 cannot reach the API.
- State-changing requests and websocket upgrades whose Origin is another site are refused (403) unless the
  origin is one the CORS configuration allows: a page on another site cannot drive the workbench.
"""

from __future__ import annotations

import hmac
from collections.abc import Iterable
from typing import Any
from urllib.parse import parse_qsl, urlencode, urlsplit

from starlette.datastructures import Headers
from starlette.responses import JSONResponse, RedirectResponse, Response
from starlette.types import ASGIApp, Receive, Scope, Send

COOKIE = "vgnav_token"
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
_SAFE_METHODS = ("GET", "HEAD", "OPTIONS")


def _hostname(host_header: str) -> str:
    """The name or address of a Host header value, without port and brackets."""
    if host_header.startswith("["):
        return host_header[1:].split("]", 1)[0]
    return host_header.rsplit(":", 1)[0] if host_header.count(":") == 1 else host_header


class Guard:
    """ASGI middleware enforcing the token, the Host check and the same-origin rule (see the module doc)."""

    def __init__(self, app: ASGIApp, *, token: str | None, allowed_hosts: Iterable[str] = LOOPBACK_HOSTS,
                 trusted_origins: Iterable[str] = ()) -> None:
        self.app = app
        self.token = token
        self.allowed_hosts = {h.lower() for h in allowed_hosts}
        self.trusted_origins = {o.rstrip("/").lower() for o in trusted_origins}

    def _token_ok(self, candidate: str | None) -> bool:
        return candidate is not None and hmac.compare_digest(candidate.encode(), self.token.encode())

    def _presented(self, scope: Scope, headers: Headers) -> tuple[str | None, bool]:
        """The token the request carries, and whether it came in the query string."""
        auth = headers.get("authorization", "")
        if auth.lower().startswith("bearer "):
            return auth[7:].strip(), False
        for part in headers.get("cookie", "").split(";"):
            name, _, value = part.strip().partition("=")
            if name == COOKIE:
                return value, False
        query = dict(parse_qsl(scope.get("query_string", b"").decode("latin-1")))
        return query.get("token"), "token" in query

    def _refusal(self, scope: Scope, headers: Headers) -> tuple[int, str] | None:
        host = _hostname(headers.get("host", "")).lower()
        if self.token is None and host not in self.allowed_hosts:
            return 403, f"host {host!r} is not served here (loopback only; expose with --host and a token)"
        origin = headers.get("origin")
        unsafe = scope["type"] == "websocket" or scope.get("method", "GET") not in _SAFE_METHODS
        if unsafe and origin and origin != "null":
            parts = urlsplit(origin)
            same = parts.netloc.lower() == headers.get("host", "").lower()
            if not same and origin.rstrip("/").lower() not in self.trusted_origins:
                return 403, f"cross-site request from {origin} refused"
        if unsafe and origin == "null":
            return 403, "request from an opaque origin refused"
        return None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = Headers(scope=scope)
        refusal = self._refusal(scope, headers)
        if refusal is None and self.token is not None:
            candidate, from_query = self._presented(scope, headers)
            if not self._token_ok(candidate):
                refusal = (401, "missing or wrong token: open the URL printed by `vgnav serve` or send "
                                "'Authorization: Bearer TOKEN'")
            elif from_query and scope["type"] == "http" and self._wants_page(scope, headers):
                await self._set_cookie_redirect(scope, receive, send)
                return
        if refusal is None:
            await self.app(scope, receive, send)
            return
        status, message = refusal
        response = JSONResponse({"detail": message, "errors": []}, status_code=status,
                                headers={"WWW-Authenticate": "Bearer"} if status == 401 else None)
        if scope["type"] == "websocket":
            await self._refuse_websocket(scope, receive, send, response)
            return
        await response(scope, receive, send)

    @staticmethod
    def _wants_page(scope: Scope, headers: Headers) -> bool:
        return scope.get("method") == "GET" and not scope["path"].startswith("/api/") and \
            "text/html" in headers.get("accept", "")

    async def _set_cookie_redirect(self, scope: Scope, receive: Receive, send: Send) -> None:
        query = [(k, v) for k, v in parse_qsl(scope.get("query_string", b"").decode("latin-1")) if k != "token"]
        target = scope["path"] + (f"?{urlencode(query)}" if query else "")
        response: Response = RedirectResponse(target, status_code=303)
        response.set_cookie(COOKIE, self.token or "", httponly=True, samesite="strict", path="/")
        await response(scope, receive, send)

    @staticmethod
    async def _refuse_websocket(scope: Scope, receive: Receive, send: Send, response: Response) -> None:
        message: dict[str, Any] = await receive()
        if message["type"] != "websocket.connect":
            return
        if "websocket.http.response" in scope.get("extensions", {}):
            await send({"type": "websocket.http.response.start", "status": response.status_code,
                        "headers": response.raw_headers})
            await send({"type": "websocket.http.response.body", "body": response.body})
        else:
            await send({"type": "websocket.close", "code": 1008})
