"""Who may use the GUI: the page it served, opened with its secret token.

A viser server answers any websocket client: a page on any site the user
visits could open ``ws://127.0.0.1:8080``, get a tab and edit or save the
task. So the server here checks every request before viser sees it:

- the page (any HTTP GET) is served only with the server's token: in the URL
  printed at start (``http://127.0.0.1:8080/?token=...``, like Jupyter's) or
  in the cookie that URL sets (``taskspec-token-PORT``: HttpOnly,
  SameSite=Strict, this server's port). Without it: 403 and a line saying
  which URL to open;
- the websocket upgrade needs both its own origin and the token. The
  ``Origin`` header must be the page's (``http://HOST:PORT``; for a loopback
  host any of 127.0.0.1 / localhost / [::1] on that port; for a wildcard or
  network address the ``Host`` the browser asked for), and the token comes in
  that cookie (which the browser sends with the upgrade of the page's own
  websocket: viser's client connects to the page's address without its query
  string) or as ``?token=`` in the websocket URL (non-browser clients). A
  request without both is refused in the handshake (403): no websocket, so
  no tab, no state sent, no edit read.

viser (1.1.1) offers no hook for this: its ``WebsockServer`` passes its own
``process_request`` (the static file server) to ``websockets.asyncio.server.serve``
from its server thread, inside ``ViserServer.__init__``. :func:`guarded_server`
therefore replaces ``websockets.asyncio.server.serve`` while (and only while)
the ``ViserServer`` is built, with a function that wraps viser's
``process_request`` in :meth:`Access.process_request`, and fails closed: if
viser did not call it (another viser), the server is stopped and an error
raised. ``tests/test_reliability_gui.py`` pins the behaviour with a real
websocket client.
"""

from __future__ import annotations

import hmac
import http
import ipaddress
import secrets
import sys
import threading
from http.cookies import CookieError, SimpleCookie
from urllib.parse import parse_qs, urlsplit

import viser
import websockets.asyncio.server

LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
"""the names a browser may use for a loopback server's page (its Origin host)"""
WILDCARD = ("0.0.0.0", "::", "")
MAX_REASONS = 20
"""distinct refusal reasons kept (and printed once each): a page retrying with new Origins stays bounded"""
_SERVE_LOCK = threading.Lock()
"""one server built at a time: websockets' serve is replaced while viser builds one"""


def is_loopback(host: str) -> bool:
    """Whether ``host`` binds this machine only (127.0.0.0/8, ::1, localhost)."""
    if host.strip("[]").lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def make_token() -> str:
    """A fresh secret: 32 random bytes, URL-safe (43 characters)."""
    return secrets.token_urlsafe(32)


def _one(headers, name: str) -> str | None:
    """The header's value if it is there exactly once (twice is as good as absent: refused)."""
    values = headers.get_all(name)
    return values[0] if len(values) == 1 else None


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def page_url(host: str, port: int, token: str) -> str:
    """The URL to open: the page with the token (a wildcard host is shown as 127.0.0.1)."""
    shown = "127.0.0.1" if host in WILDCARD else _url_host(host)
    return f"http://{shown}:{port}/?token={token}"


class Access:
    """The checks of one server: its ``host`` (as bound) and its ``token``. ``refused`` counts the
    refused requests, ``reasons`` the distinct reasons (each printed once to stderr)."""

    def __init__(self, host: str, token: str | None = None, *, quiet: bool = False):
        self.host = host
        self.token = token or make_token()
        self.quiet = quiet
        self.installed = False
        """whether viser's request handler was wrapped (see :func:`guarded_server`)"""
        self.refused = 0
        self.reasons: list[str] = []
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ the checks

    def cookie_name(self, port: int) -> str:
        return f"taskspec-token-{port}"

    def token_ok(self, given: str | None) -> bool:
        return given is not None and hmac.compare_digest(given.encode(), self.token.encode())

    def allowed_origins(self, port: int, host_header: str | None = None) -> set[str]:
        """The ``Origin`` values of this server's own page."""
        if is_loopback(self.host):
            names = set(LOOPBACK_NAMES) | {_url_host(self.host)}
            return {f"http://{n}:{port}" for n in names}
        origins = set() if self.host in WILDCARD else {f"http://{_url_host(self.host)}:{port}"}
        if host_header:  # a network address: the page is wherever the browser asked for it
            origins.add(f"http://{host_header.strip().lower()}")
        return origins

    def _given_token(self, request, port: int) -> str | None:
        query = parse_qs(urlsplit(request.path).query)
        if "token" in query:
            return query["token"][0]
        for header in request.headers.get_all("Cookie"):
            try:
                jar = SimpleCookie(header)
            except CookieError:
                continue
            morsel = jar.get(self.cookie_name(port))
            if morsel is not None:
                return morsel.value
        return None

    def refusal(self, request, port: int) -> str | None:
        """Why a websocket upgrade is refused (None: it is this server's page, with the token)."""
        origin = _one(request.headers, "Origin")
        if origin is None:
            return "no Origin header (or more than one)"
        if origin.lower() not in self.allowed_origins(port, _one(request.headers, "Host")):
            return f"Origin {origin[:80]!r} is not this server's page"
        if not self.token_ok(self._given_token(request, port)):
            return "no valid token (open the URL printed at start)"
        return None

    # ------------------------------------------------------------------ the wrapper

    def process_request(self, inner):
        """``inner`` (viser's file server, or None) behind the checks, as websockets calls it."""
        def guarded(connection, request):
            port = connection.local_address[1]
            if any(v.strip().lower() == "websocket" for v in request.headers.get_all("Upgrade")):
                why = self.refusal(request, port)
                if why is not None:
                    return self._refuse(connection, f"websocket refused: {why}")
                return inner(connection, request) if inner is not None else None
            given = self._given_token(request, port)
            in_url = "token" in parse_qs(urlsplit(request.path).query)
            if not self.token_ok(given):
                return self._refuse(connection, "page refused: no valid token: open the URL taskspec gui printed "
                                                "(http://HOST:PORT/?token=...)")
            response = inner(connection, request) if inner is not None else None
            if response is None or response.status_code == http.HTTPStatus.NOT_FOUND:
                # (viser's 404 has no body: a browser shows its own error page, of another origin)
                return connection.respond(http.HTTPStatus.NOT_FOUND, "taskspec GUI: not found\n")
            if in_url and response.status_code == 200:  # the token from the URL: later requests carry it
                response.headers["Set-Cookie"] = (f"{self.cookie_name(port)}={self.token}; Path=/; HttpOnly; "
                                                  "SameSite=Strict")
            return response

        self.installed = True
        return guarded

    def _refuse(self, connection, why: str):
        with self._lock:
            self.refused += 1
            new = why not in self.reasons and len(self.reasons) < MAX_REASONS
            if new:
                self.reasons.append(why)
        if new and not self.quiet:
            print(f"taskspec GUI: {why} (said once)", file=sys.stderr, flush=True)
        return connection.respond(http.HTTPStatus.FORBIDDEN, f"taskspec GUI: {why}\n")


def guarded_server(host: str, port: int, access: Access, **kwargs) -> viser.ViserServer:
    """A ``viser.ViserServer`` (``kwargs`` are its) whose every request passes ``access``'s checks
    first. See the module's docstring for why websockets' ``serve`` is wrapped while it is built."""
    real = websockets.asyncio.server.serve

    def serve(handler, *args, process_request=None, **kw):
        return real(handler, *args, process_request=access.process_request(process_request), **kw)

    with _SERVE_LOCK:
        websockets.asyncio.server.serve = serve
        try:
            # ViserServer starts its server thread and waits until it listens: every call of
            # serve (one per port tried) happens before this returns
            server = viser.ViserServer(host=host, port=port, **kwargs)
        finally:
            websockets.asyncio.server.serve = real
    if not access.installed:
        server.stop()
        raise RuntimeError("the GUI's access check could not be installed: this viser does not serve through "
                           "websockets.asyncio.server.serve (viser 1.1.1 does)")
    return server
