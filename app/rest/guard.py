"""The workbench's front door: token check, Host check and cross-site refusal, for HTTP and websocket alike.

One rule (`AccessRule`) decides for both servers: the FastAPI app (`Guard`, ASGI middleware) and the viser scene's
own port (app/viser_shim.py runs it on every request and websocket handshake there).

- With a token (exposed server), every request must carry it: `Authorization: Bearer TOKEN`, the `vgnav_token`
  cookie, or `?token=TOKEN`. A page opened with `?token=` gets the cookie (HttpOnly, SameSite=Strict) and is
  redirected to the same URL without it, so the dashboard, its iframe and the scene's websocket carry it. Missing
  or wrong: 401 (a websocket upgrade is refused with 401 before it is accepted).
- Without a token (loopback server), the Host header must name a loopback address: a web page that rebinds its
  DNS name to 127.0.0.1 cannot reach the server.
- State-changing requests and websocket upgrades whose Origin is another site are refused (403) unless the
  origin is one the CORS configuration allows: a page on another site cannot drive the workbench. "Another site"
  is any origin but the server's own: the API compares the Origin with the Host header; the viser port, whose
  origins are known, compares it with that list (`own_origins`).
"""

from __future__ import annotations

import hmac
import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Protocol
from urllib.parse import parse_qsl, urlencode, urlsplit

from starlette.datastructures import Headers
from starlette.responses import JSONResponse, Response
from starlette.types import ASGIApp, Receive, Scope, Send

COOKIE = "vgnav_token"
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
_SAFE_METHODS = ("GET", "HEAD", "OPTIONS")
TOKEN_MISSING = "missing or wrong token: open the URL printed by `vgnav serve` or send 'Authorization: Bearer TOKEN'"


class HeaderLookup(Protocol):
    """Case-insensitive header access (starlette's and websockets' Headers both have it)."""

    def get(self, key: str, default: Any = None) -> Any: ...


@dataclass(frozen=True)
class Refusal:
    """A request refused: the HTTP status and a one-line reason."""

    status: int
    message: str


@dataclass(frozen=True)
class CookieRedirect:
    """The token came in a page's query: set the cookie (the Set-Cookie value) and redirect to `location`."""

    location: str
    set_cookie: str


_HOST_HEADER = re.compile(r"^(?:\[(?P<v6>[0-9A-Fa-f:.]+)\]|(?P<name>[A-Za-z0-9._-]+))(?::\d{1,5})?$")


def _hostname(host_header: str) -> str | None:
    """The name or address of a Host header value (RFC 9110: host [":" port]), without port and brackets; None
    for anything else ('127.0.0.1:8080@evil', a path, a space), which no client sends."""
    match = _HOST_HEADER.match(host_header)
    if match is None:
        return None
    return match["v6"] or match["name"]


def loopback_origins(*ports: int) -> tuple[str, ...]:
    """The http://127.0.0.1:PORT and http://localhost:PORT origins of each port."""
    return tuple(f"http://{host}:{port}" for port in ports for host in ("127.0.0.1", "localhost"))


class AccessRule:
    """Who may use one server: the token (exposed), the Host names (loopback), the origins allowed to drive it."""

    def __init__(self, *, token: str | None, allowed_hosts: Iterable[str] = LOOPBACK_HOSTS,
                 trusted_origins: Iterable[str] = (), own_origins: Iterable[str] | None = None) -> None:
        self.token = token
        self.allowed_hosts = {h.lower() for h in allowed_hosts}
        self.trusted_origins = {o.rstrip("/").lower() for o in trusted_origins}
        self.own_origins = None if own_origins is None else {o.rstrip("/").lower() for o in own_origins}

    def decide(self, *, websocket: bool, method: str, path: str, query: str,
               headers: HeaderLookup) -> Refusal | CookieRedirect | None:
        """None to let the request through, else the refusal or the cookie redirect to answer it with."""
        refusal = self._refusal(websocket, method, headers)
        if refusal is not None or self.token is None:
            return refusal
        candidate, from_query = self._presented(query, headers)
        if candidate is None or not hmac.compare_digest(candidate.encode(), self.token.encode()):
            return Refusal(401, TOKEN_MISSING)
        if from_query and not websocket and method == "GET" and not path.startswith("/api/") and \
                "text/html" in headers.get("accept", ""):
            kept = [(k, v) for k, v in parse_qsl(query) if k != "token"]
            return CookieRedirect(path + (f"?{urlencode(kept)}" if kept else ""),
                                  f"{COOKIE}={self.token}; HttpOnly; Path=/; SameSite=strict")
        return None

    def _own(self, origin: str, host_header: str) -> bool:
        if self.own_origins is None:
            return urlsplit(origin).netloc.lower() == host_header.lower()
        return origin.rstrip("/").lower() in self.own_origins

    def _refusal(self, websocket: bool, method: str, headers: HeaderLookup) -> Refusal | None:
        host_header = headers.get("host", "")
        host = _hostname(host_header)
        if host is None:
            return Refusal(400, f"Host header {host_header[:80]!r} is not host[:port]")
        host = host.lower()
        if self.token is None and host not in self.allowed_hosts:
            return Refusal(403, f"host {host!r} is not served here (loopback only; expose with --host and a token)")
        origin = headers.get("origin")
        if not origin or not (websocket or method not in _SAFE_METHODS):
            return None
        if origin == "null":
            return Refusal(403, "request from an opaque origin refused")
        if not self._own(origin, host_header) and origin.rstrip("/").lower() not in self.trusted_origins:
            return Refusal(403, f"cross-site request from {origin} refused")
        return None

    @staticmethod
    def _presented(query: str, headers: HeaderLookup) -> tuple[str | None, bool]:
        """The token the request carries, and whether it came in the query string."""
        auth = headers.get("authorization", "")
        if auth.lower().startswith("bearer "):
            return auth[7:].strip(), False
        for part in headers.get("cookie", "").split(";"):
            name, _, value = part.strip().partition("=")
            if name == COOKIE:
                return value, False
        found = dict(parse_qsl(query))
        return found.get("token"), "token" in found


class Guard:
    """ASGI middleware enforcing the API's AccessRule (see the module doc)."""

    def __init__(self, app: ASGIApp, *, token: str | None, allowed_hosts: Iterable[str] = LOOPBACK_HOSTS,
                 trusted_origins: Iterable[str] = ()) -> None:
        self.app = app
        self.rule = AccessRule(token=token, allowed_hosts=allowed_hosts, trusted_origins=trusted_origins)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        verdict = self.rule.decide(websocket=scope["type"] == "websocket", method=scope.get("method", "GET"),
                                   path=scope["path"], query=scope.get("query_string", b"").decode("latin-1"),
                                   headers=Headers(scope=scope))
        if verdict is None:
            await self.app(scope, receive, send)
            return
        if isinstance(verdict, CookieRedirect):
            await Response(status_code=303, headers={"location": verdict.location,
                                                     "set-cookie": verdict.set_cookie})(scope, receive, send)
            return
        response = JSONResponse({"detail": verdict.message, "errors": []}, status_code=verdict.status,
                                headers={"WWW-Authenticate": "Bearer"} if verdict.status == 401 else None)
        if scope["type"] == "websocket":
            await self._refuse_websocket(scope, receive, send, response)
            return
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
