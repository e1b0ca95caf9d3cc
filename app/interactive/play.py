"""``snippet play``: an interactive activity snippet (section 7.3) on a local page.

``snippet play --activity "cook onion soup"`` loads the default model that knows the label (``--model`` for
another checkpoint) and the shipped spec of the venue it learnt the label in (``--venue`` for another), starts
a :class:`app.interactive.session.Session` (around a real scene with ``--scene ROOM.json``, section 7.4) and serves
the play page on ``http://127.0.0.1:PORT/`` until Ctrl-C. On the page the player moves their character with
the arrow keys or WASD and picks symbolic actions with the mouse; each action is one new keyframe, which the
generator completes and the solver poses (section 7.3, steps 1-3).

The server listens on the loopback interface only, and nothing else: it holds one session, which is not
thread-safe, so every request takes one lock. It writes no files and evaluates nothing it is sent. Its
endpoints, each answering JSON but the first two:

``GET /``, ``GET /play.js``
    the page (``app/interactive/play.html``) and its script (``app/interactive/play.js``), self-contained: nothing is
    fetched from anywhere but this server.
``GET /api/state``
    :func:`app.interactive.session.session_state` of the session, with ``reach`` (metres within which the player can
    act), ``move_step`` (how far the player's character moves per key press) and ``edge_colours`` (the
    3D viewer's colour of each edge category) added for the page.
``POST /api/move`` ``{"x": X, "y": Y, "body": RADIANS?}``
    put the player's character there (no new keyframe).
``POST /api/step`` ``{"action": {"verb": ..., ...}}`` or ``{"index": I}``
    take an action, given in full or as an index into the state's current ``actions``.

A move or an action the session refuses (:class:`app.interactive.session.IllegalAction`) answers ``409`` with the
unchanged state and its ``message`` saying why; the session goes on. A request that is not what these
endpoints take (not JSON, a missing or mistyped field) answers ``400`` with ``{"message": ...}``; a POST
that is not ``application/json`` ``415`` (which also keeps other sites' pages from posting forms to it); a
``Host`` header other than this server's ``403`` (against DNS rebinding), and so does a POST whose ``Origin`` is
another site's; any other path ``404``. A body nested more than 8 levels deep, with NaN or an integer of more than
40 digits is a ``400`` (:func:`snippet.guard.loads_json`).

Under load it stays bounded: 16 worker threads answer every connection (the others wait in a listen backlog of
512, not the standard 5 that reset them), a connection idle or sending too slowly for 15 s is closed, and a
client that went away mid-answer (a closed tab: a broken pipe, a reset) is no traceback on the terminal.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import traceback
from concurrent.futures import ThreadPoolExecutor
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources

from app.export.viewer import edge_colours
from app.interactive.session import REACH, Action, IllegalAction, session_state
from snippet import guard
from snippet.errors import UserError

HOST = "127.0.0.1"  # the loopback interface only: the page is for the person at this machine
MOVE_STEP = 0.15  # metres the player's character moves per key press on the page
MAX_BODY = 64 * 1024  # bytes of a request body; the largest real one is an action of a few hundred
MAX_BODY_DEPTH = 8  # levels of JSON nesting of a request body; an action has 3
WORKERS = 16  # threads answering requests: a page keeps one or two connections; more wait their turn
BACKLOG = 512  # connections the kernel queues while the workers are busy (the standard server's 5 reset them)
IDLE_SECONDS = 15  # a connection that sends nothing (or a request too slowly) for this long is closed
GONE = (BrokenPipeError, ConnectionResetError, ConnectionAbortedError, TimeoutError)  # a client that went away
PAGES = {"/": ("play.html", "text/html; charset=utf-8"), "/play.js": ("play.js", "text/javascript; charset=utf-8")}
# the browser lets the page load from and talk to this server only, so a page that needed the network would fail
CONTENT_SECURITY_POLICY = ("default-src 'none'; script-src 'self'; connect-src 'self'; style-src 'unsafe-inline'; "
                           "img-src data:; base-uri 'none'; form-action 'none'; frame-ancestors 'none'")


class BadRequest(Exception):
    """A request the endpoints do not take; ``status`` is the HTTP status to answer."""

    def __init__(self, message: str, status: HTTPStatus = HTTPStatus.BAD_REQUEST):
        super().__init__(message)
        self.status = status


class PlayServer(ThreadingHTTPServer):
    """The play page's server: one :class:`~app.interactive.session.Session` behind one lock, on ``127.0.0.1`` only.

    Parameters
    ----------
    session:
        The session to play.
    port:
        The port to listen on; 0 (the default) picks a free one (``server_address[1]`` says which).
    log:
        Where to say what each step did (one line per keyframe); ``None`` says nothing.
    """

    daemon_threads = True  # a browser's open connection never keeps Ctrl-C waiting
    request_queue_size = BACKLOG

    def __init__(self, session, port: int = 0, log=None):
        # a bounded pool instead of a thread per connection: 300 idle connections are 16 threads, not 301
        self.pool = ThreadPoolExecutor(max_workers=WORKERS, thread_name_prefix="play")
        self.session = session
        self.lock = threading.Lock()
        self.log = log
        self.edge_colours = edge_colours(session.spec)  # the 3D viewer's colours: the same category, the same colour
        page = resources.files("app.interactive")
        self.files = {path: page.joinpath(name).read_bytes() for path, (name, _) in PAGES.items()}
        super().__init__((HOST, port), PlayHandler)

    def process_request(self, request, client_address):  # socketserver's hook: one pool task per connection
        self.pool.submit(self.process_request_thread, request, client_address)

    def handle_error(self, request, client_address):  # a client that went away is no error of the game
        error = sys.exc_info()[1]
        if not isinstance(error, GONE):
            super().handle_error(request, client_address)

    def server_close(self):
        super().server_close()
        self.pool.shutdown(wait=False, cancel_futures=True)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"

    # -- what the endpoints do (each under the lock) ------------------------------------------------------------

    def state(self, message: str = "") -> dict:
        return {**session_state(self.session, message), "reach": REACH, "move_step": MOVE_STEP,
                "edge_colours": self.edge_colours}

    def move(self, request: dict) -> tuple[HTTPStatus, dict]:
        _only(request, ("x", "y", "body"), "a move")
        x, y = _number(request, "x"), _number(request, "y")
        body = _number(request, "body") if request.get("body") is not None else None
        with self.lock:
            try:
                self.session.move(x, y, body)
            except IllegalAction as refused:
                return HTTPStatus.CONFLICT, self.state(str(refused))
            return HTTPStatus.OK, self.state()

    def step(self, request: dict) -> tuple[HTTPStatus, dict]:
        _only(request, ("action", "index"), "a step")
        if ("action" in request) == ("index" in request):
            raise BadRequest('a step is {"action": {"verb": ...}} or {"index": N}, one of the two')
        action = None
        if "action" in request:
            given = request["action"]
            if not isinstance(given, dict):
                raise BadRequest('"action" must be an object such as {"verb": "wait"}')
            try:
                action = Action.from_dict(given)  # its checks are of the request's shape: a 400, not a refusal
            except IllegalAction as malformed:
                raise BadRequest(str(malformed)) from None
        index = request.get("index")
        if "index" in request and (not isinstance(index, int) or isinstance(index, bool)):
            raise BadRequest('"index" must be a whole number')
        with self.lock:
            if action is None:
                actions = self.session.actions()
                if not 0 <= index < len(actions):
                    return HTTPStatus.CONFLICT, self.state(
                        f"there is no action {index} now; the player has {len(actions)} (0 to {len(actions) - 1})")
                action = actions[index]
            try:
                step = self.session.step(action)
            except IllegalAction as refused:
                return HTTPStatus.CONFLICT, self.state(str(refused))
            if self.log is not None:
                print(f"keyframe {len(self.session.keyframes)}: {action.text} ({step.satisfied}/{step.total} "
                      f"constraints met, {step.seconds['total']:.2f} s)", file=self.log, flush=True)
            return HTTPStatus.OK, self.state()


class PlayHandler(BaseHTTPRequestHandler):
    """One request to a :class:`PlayServer`."""

    server: PlayServer
    protocol_version = "HTTP/1.1"  # keep-alive: a held arrow key is one request per press
    server_version = "snippet-play"
    timeout = IDLE_SECONDS  # the socket's timeout: an idle or slow connection is closed, its worker freed

    def handle_one_request(self):
        try:
            super().handle_one_request()
        except GONE:  # the browser closed the tab mid-answer: nothing to tell anyone
            self.close_connection = True

    def do_GET(self):  # noqa: N802 (http.server's name)
        if not self._host_allowed():
            return
        path = self.path.split("?", 1)[0]
        if path in PAGES:
            self._send(HTTPStatus.OK, self.server.files[path], PAGES[path][1])
        elif path == "/api/state":
            with self.server.lock:
                state = self.server.state()
            self._json(HTTPStatus.OK, state)
        else:
            self._json(HTTPStatus.NOT_FOUND, {"message": f"no page {path!r} here; the game is at /"})

    def do_POST(self):  # noqa: N802
        if not self._host_allowed() or not self._origin_allowed():
            return
        path = self.path.split("?", 1)[0]
        endpoint = {"/api/move": self.server.move, "/api/step": self.server.step}.get(path)
        try:
            raw = self._read_body()  # read even for a 404, so that the connection can take the next request
            if endpoint is None:
                raise BadRequest(f"nothing to post to at {path!r}: /api/move or /api/step", HTTPStatus.NOT_FOUND)
            status, state = endpoint(self._parse(raw))
        except BadRequest as bad:
            self._json(bad.status, {"message": str(bad)})
            return
        except Exception as error:  # a bug: the page says so, the traceback goes to the terminal, the game goes on
            traceback.print_exc(file=sys.stderr)
            self._json(HTTPStatus.INTERNAL_SERVER_ERROR, {"message": f"internal error: {error!r} (see the terminal)"})
            return
        self._json(status, state)

    def _host_allowed(self) -> bool:
        host = self.headers.get("Host")
        port = self.server.server_address[1]
        if host is None or host in (f"{HOST}:{port}", f"localhost:{port}"):
            return True
        self._json(HTTPStatus.FORBIDDEN, {"message": f"this server answers to {HOST}:{port} only, not {host!r}"})
        self.close_connection = True
        return False

    def _origin_allowed(self) -> bool:
        """A POST from another site's page (its ``Origin``) is refused: only this server's page may act."""
        origin = self.headers.get("Origin")
        port = self.server.server_address[1]
        if origin is None or origin in (f"http://{HOST}:{port}", f"http://localhost:{port}"):
            return True
        self._json(HTTPStatus.FORBIDDEN, {"message": f"requests from {origin[:80]!r} are refused; the game's page "
                                                     f"is http://{HOST}:{port}/"})
        self.close_connection = True
        return False

    def _read_body(self) -> bytes:
        length = self.headers.get("Content-Length")
        try:
            length = int(length)
        except (TypeError, ValueError):
            self.close_connection = True
            raise BadRequest("a POST needs a Content-Length", HTTPStatus.LENGTH_REQUIRED) from None
        if not 0 <= length <= MAX_BODY:
            self.close_connection = True  # the body is left unread
            raise BadRequest(f"a request body is at most {MAX_BODY} bytes", HTTPStatus.REQUEST_ENTITY_TOO_LARGE)
        return self.rfile.read(length)

    def _parse(self, raw: bytes) -> dict:
        kind = (self.headers.get("Content-Type") or "").split(";", 1)[0].strip().lower()
        if kind != "application/json":
            raise BadRequest(f"send JSON (Content-Type: application/json), not {kind or 'no type'!r}",
                             HTTPStatus.UNSUPPORTED_MEDIA_TYPE)
        try:
            data = guard.loads_json(raw.decode("utf-8"), "the request body", max_depth=MAX_BODY_DEPTH)
        except UnicodeDecodeError as error:
            raise BadRequest(f"the request body is not JSON: {error}") from None
        except UserError as error:  # not JSON, nested too deeply, NaN, an integer of thousands of digits
            raise BadRequest(f"the request body is not JSON this server takes: {error}") from None
        if not isinstance(data, dict):
            raise BadRequest(f"the request body must be a JSON object, not {type(data).__name__}")
        return data

    def _json(self, status: HTTPStatus, data: dict) -> None:
        self._send(status, json.dumps(data).encode("utf-8"), "application/json; charset=utf-8")

    def _send(self, status: HTTPStatus, body: bytes, content_type: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        if content_type.startswith("text/html"):
            self.send_header("Content-Security-Policy", CONTENT_SECURITY_POLICY)
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format, *args):  # noqa: A002 (http.server's name)
        pass  # one line per key press would bury the step lines; errors are printed where they happen


def _only(request: dict, fields: tuple[str, ...], what: str) -> None:
    unknown = sorted(set(request) - set(fields))
    if unknown:
        raise BadRequest(f"{what} takes {', '.join(repr(f) for f in fields)}; unknown field {unknown[0]!r}")


def _number(request: dict, key: str) -> float:
    value = request.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise BadRequest(f"{key!r} must be a finite number (metres or radians), got {json.dumps(value)}")
    return float(value)
