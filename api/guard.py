"""What every request to the service passes before a route sees it, and what every answer carries.

- **Host** must be one of the allowed names (localhost's by default): a page on
  another site whose name an attacker re-points at 127.0.0.1 (DNS rebinding)
  sends its own name as Host, and is answered 421.
- **Origin**, on a request that changes something (POST, PUT, PATCH, DELETE),
  must be the service's own origin when a browser sends one: a page on another
  origin can send a form or a ``no-cors`` fetch without asking (CSRF), but its
  browser names its origin.  Clients that are not browsers send no Origin.
- **Headers** on every answer: a Content-Security-Policy that lets the page
  load only what the service serves and be framed by nobody, ``nosniff`` and
  ``no-referrer``.
"""

from __future__ import annotations

import json
from collections.abc import Iterable

#: the names of this machine a local client uses
LOCAL_HOSTS = ("localhost", "127.0.0.1", "::1")
#: the page's policy: scripts, styles and connections only from the service; the map image is a blob and the
#: page's icon a data URL; no frame may hold it
CSP = "default-src 'self'; img-src 'self' data: blob:; frame-ancestors 'none'; base-uri 'none'; form-action 'self'"
SECURITY_HEADERS = ((b"x-content-type-options", b"nosniff"), (b"referrer-policy", b"no-referrer"),
                    (b"x-frame-options", b"DENY"))
CHANGES = frozenset({"POST", "PUT", "PATCH", "DELETE"})


def answer_headers(policy: str) -> list[tuple[bytes, bytes]]:
    """The headers every answer carries, with ``policy`` as its Content-Security-Policy."""
    return [*SECURITY_HEADERS, (b"content-security-policy", policy.encode())]


def problem_body(status: int, title: str, detail: str, field: str | None = None, **extra) -> dict:
    """An RFC 9457 problem document: type, title, status, detail, and the request field at fault where there is
    one (every error the service answers is one of these)."""
    body = {"type": f"https://wheelplan.invalid/problems/{title.lower().replace(' ', '-')}", "title": title,
            "status": status, "detail": detail, **extra}
    if field:
        body["field"] = field
    return body


def host_name(host: str) -> str:
    """The name of a Host header's value, without its port ('[::1]:8000' -> '::1'), lower case."""
    host = host.strip().lower()
    if host.startswith("["):
        return host[1:host.find("]")] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


class Guard:
    """ASGI middleware: the Host allow-list, the Origin check and the security headers of the module docstring.
    ``hosts``: the names (without port) a request may address; ``"*"`` among them allows any.  ``csp``: path ->
    the Content-Security-Policy of that path, where it differs from CSP."""

    def __init__(self, app, hosts: Iterable[str] = LOCAL_HOSTS, csp: dict[str, str] | None = None):
        self.app = app
        self.hosts = {h.lower().strip("[]") for h in hosts}
        self.csp = csp or {}

    async def _refuse(self, send, status: int, title: str, detail: str, field: str) -> None:
        body = json.dumps(problem_body(status, title, detail, field)).encode()
        await send({"type": "http.response.start", "status": status, "headers": [
            (b"content-type", b"application/problem+json"), (b"content-length", str(len(body)).encode()),
            *answer_headers(CSP)]})
        await send({"type": "http.response.body", "body": body})

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = {k.decode("latin-1"): v.decode("latin-1") for k, v in scope.get("headers") or ()}
        host = headers.get("host", "")
        if "*" not in self.hosts and host_name(host) not in self.hosts:
            return await self._refuse(send, 421, "Host not allowed", f"this service answers to "
                                      f"{', '.join(sorted(self.hosts))}, not {host[:100]!r} (serve --allowed-host "
                                      "adds a name)", "Host")
        origin = headers.get("origin")
        if origin is not None and scope["method"] in CHANGES:
            own = f"{scope.get('scheme', 'http')}://{host}".lower()
            if origin.lower() != own:
                return await self._refuse(send, 403, "Origin not allowed", f"a request from a page at "
                                          f"{origin[:100]!r} may not change this service's maps or plans (its "
                                          f"own origin is {own[:100]!r})", "Origin")
        extra = answer_headers(self.csp.get(scope.get("path", ""), CSP))

        async def with_headers(message):
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", ()), *extra]}
            await send(message)

        return await self.app(scope, receive, with_headers)
