"""The design page's door: only the page ``vinedesign serve`` printed may use the server.

Binding to 127.0.0.1 keeps other machines out, not other web pages: any page the user's browser
shows can send requests to ``http://127.0.0.1:PORT``. A cross-origin "simple" request (a form
or ``text/plain`` POST) is sent without a CORS preflight, and a DNS-rebinding page reaches the
server under its own host name and reads the answers. :class:`Gate` (one ASGI middleware in
front of every route) refuses, in this order:

1. a ``Host`` header that is not a loopback name (``127.0.0.1``, ``localhost``, ``[::1]``, or the
   ``--host`` served) with the served port -- 403 (DNS rebinding);
2. an ``Origin`` header other than the server's own (``null`` included) -- 403 (cross-origin);
3. a request to ``/`` or ``/api/...`` without the session token -- 403. The token is made at each
   start (``secrets.token_urlsafe``, 192 bits), printed in the address (``/?token=...``); opening
   that address sets it as a ``SameSite=Strict``, ``HttpOnly`` cookie for that port, and the page
   also sends it in the ``X-Vinedesign-Token`` header (as Jupyter's token does);
4. a POST whose ``Content-Type`` is not ``application/json`` -- 415 (a form or ``text/plain``
   body is what a cross-site page can send without asking the browser first).

The static files (the page's own code, the same for everyone) need only the first two checks.
Every refusal is JSON ``{"error", "kind": "request", "problems": []}`` naming the header, its
value, the rule and what is valid.
"""

from __future__ import annotations

import hmac
import json
import secrets
from dataclasses import dataclass, field
from http.cookies import SimpleCookie
from urllib.parse import parse_qs

LOOPBACK = ("127.0.0.1", "localhost", "[::1]")
TOKEN_HEADER = "x-vinedesign-token"
TOKEN_QUERY = "token"


def new_token() -> str:
    """A fresh session token: 24 random bytes, URL-safe base64 (32 characters)."""
    return secrets.token_urlsafe(24)


def cookie_name(port: int | None) -> str:
    """The token cookie's name; cookies ignore the port, so the name carries it (two servers on
    two ports of one machine keep their own)."""
    return f"vinedesign-token-{port or 0}"


def split_host(value: str) -> tuple[str, int | None] | None:
    """``("127.0.0.1", 8000)`` of a Host header ``127.0.0.1:8000`` (``[::1]:8000`` keeps its
    brackets); None when it is not host[:port]."""
    value = value.strip().lower()
    if value.startswith("["):
        end = value.find("]")
        if end < 0:
            return None
        name, rest = value[:end + 1], value[end + 1:]
        if rest and not rest.startswith(":"):
            return None
        port_text = rest[1:] if rest else None
    else:
        name, sep, port_text = value.partition(":")
        if not sep:
            port_text = None
    if not name:
        return None
    if port_text is None:
        return name, None
    if not port_text.isdigit() or len(port_text) > 5:
        return None
    return name, int(port_text)


@dataclass
class Door:
    """What the gate lets in: the session ``token``, the ``port`` served (None until the server
    listens: then any port is taken, as under a test client) and the extra host names allowed
    beside the loopback ones (the ``--host`` served, when it is not a wildcard)."""

    token: str = field(default_factory=new_token)
    port: int | None = None
    hosts: tuple[str, ...] = ()

    def allowed_hosts(self) -> tuple[str, ...]:
        return LOOPBACK + tuple(h.lower() for h in self.hosts if h.lower() not in LOOPBACK)

    def url(self, host: str, port: int) -> str:
        """The address to open: the page with the token."""
        shown = f"[{host}]" if ":" in host else host
        return f"http://{shown}:{port}/?{TOKEN_QUERY}={self.token}"

    def refusal(self, method: str, path: str, headers: dict[str, str], query: str) -> tuple[int, str] | None:
        """(status, message) when the request is refused, None when it may pass."""
        host_value = headers.get("host", "")
        host = split_host(host_value)
        if host is None or host[0] not in self.allowed_hosts() or (
                self.port is not None and host[1] != self.port):
            where = f"{self.allowed_hosts()[0]}:{self.port}" if self.port else "127.0.0.1:PORT"
            return 403, (f"Host = {host_value!r}: this server answers only requests addressed to this machine by its "
                         f"loopback name ({', '.join(self.allowed_hosts())}) and its port{f' {self.port}' if self.port else ''} "
                         f"(a page under another name is a DNS-rebinding attempt); valid: open http://{where}/ as "
                         "vinedesign serve printed it")
        origin = headers.get("origin")
        if origin is not None and origin.strip().lower() != f"http://{host_value.strip().lower()}":
            return 403, (f"Origin = {origin!r}: a request from another web page (or an opaque 'null' origin) is refused; "
                         f"valid: requests from the page itself, Origin http://{host_value.strip()}")
        if path == "/" or path.startswith("/api/"):
            given = [headers.get(TOKEN_HEADER, ""), self._cookie(headers.get("cookie", ""))]
            if path == "/":  # the address printed carries it (a cookie of an earlier start may be stale)
                given.append((parse_qs(query).get(TOKEN_QUERY) or [""])[0])
            if not any(hmac.compare_digest(g.encode(), self.token.encode()) for g in given if g):
                what = "wrong" if any(given) else "missing"
                return 403, (f"{path}: the session token is {what}; valid: open the address vinedesign serve printed "
                             f"(http://HOST:PORT/?token=...), or send the token in the X-Vinedesign-Token header "
                             "(a new token is made at each start)")
        if method == "POST":
            ctype = headers.get("content-type", "")
            if ctype.split(";", 1)[0].strip().lower() != "application/json":
                return 415, (f"Content-Type = {ctype!r}: every POST to this server carries JSON; valid: "
                             "Content-Type: application/json (a form or text/plain body is what another site's page "
                             "can send unasked)")
        return None

    def _cookie(self, text: str) -> str:
        try:
            jar = SimpleCookie(text)
        except Exception:  # a malformed Cookie header is no token
            return ""
        morsel = jar.get(cookie_name(self.port))
        return morsel.value if morsel is not None else ""

    def set_cookie(self) -> bytes:
        return (f"{cookie_name(self.port)}={self.token}; Path=/; HttpOnly; SameSite=Strict").encode("latin-1")


class Gate:
    """ASGI middleware: :meth:`Door.refusal` before every HTTP request; the page opened with a
    valid ``?token=`` gets the token cookie."""

    def __init__(self, app, door: Door):
        self.app, self.door = app, door

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers: dict[str, str] = {}
        for k, v in scope.get("headers", []):
            key = k.decode("latin-1").lower()
            if key in headers:  # a repeated Host / Origin / token header is refused below as one odd value
                headers[key] += "," + v.decode("latin-1")
            else:
                headers[key] = v.decode("latin-1")
        query = scope.get("query_string", b"").decode("latin-1")
        refused = self.door.refusal(scope["method"], scope["path"], headers, query)
        if refused is not None:
            status, message = refused
            body = json.dumps({"error": message, "kind": "request", "problems": []}).encode()
            await send({"type": "http.response.start", "status": status,
                        "headers": [(b"content-type", b"application/json"),
                                    (b"content-length", str(len(body)).encode())]})
            await send({"type": "http.response.body", "body": body})
            return
        if scope["path"] != "/":
            return await self.app(scope, receive, send)

        async def send_with_cookie(message):
            if message["type"] == "http.response.start":
                message = dict(message, headers=list(message.get("headers", [])) + [(b"set-cookie", self.door.set_cookie())])
            await send(message)

        return await self.app(scope, receive, send_with_cookie)
