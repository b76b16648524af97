"""The local web server of `shelftote annotate`: static front-end (three.js shipped with the package,
`annotate/frontend.py`), dataset files read-only, a JSON API over `store.py`. Loopback by default; a bad
request gets a 4xx with a JSON message; nothing outside the dataset folder is read or written.

Writes are for the page this server served only: every request must name this server in its Host header (no
DNS rebinding), and a POST must carry `Content-Type: application/json`, no foreign Origin, and the per-session
token that `/api/info` gives the page (`X-Shelftote-Token`; a cross-site page can neither read it nor send a
custom header without a CORS preflight, which this server never grants)."""

from __future__ import annotations

import json
import mimetypes
import re
import secrets
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, unquote, urlparse

from shelftote.errors import InputError

from . import frontend
from .store import AffordanceStore, BadRequest, SceneStore

WEB = Path(__file__).with_name("web")
STATIC = {"/": "index.html", "/index.html": "index.html", "/app.js": "app.js", "/style.css": "style.css"}
SERVED_FILES = re.compile(r"^[\w./-]+\.(png|json|txt)$")
MAX_BODY = 10 * 1024 * 1024


def front_end_problem() -> str | None:
    if frontend.find() is None:
        return (f"the front-end library (three.js {frontend.pinned()[0]}) is not installed in {frontend.VENDOR}; "
                "reinstall shelftote, or run `python -m annotate.frontend`")
    return None


def doctor_check() -> tuple[str, str, str]:
    """`shelftote doctor`'s row for the annotation tools (entry-point group `shelftote.checks`)."""
    problem = front_end_problem()
    return ("annotation front end", "missing" if problem else "ok", problem or "three.js")


class App:
    def __init__(self, root: Path):
        self.root = Path(root).resolve()
        self.token = secrets.token_urlsafe(24)
        self.hosts: set[str] = set()  # the Host headers that name this server (set by `serve`)
        self.scenes = SceneStore(self.root) if (self.root / "dataset_info.json").is_file() else None
        has_arc = (self.root / "color-input").is_dir() or (self.root / "heightmap-color").is_dir()
        self.affordance = AffordanceStore(self.root) if has_arc else None
        if self.scenes is None and self.affordance is None:
            raise InputError(self.root, "neither a canonical dataset (dataset_info.json) nor an ARC affordance "
                                        "folder (color-input/ or heightmap-color/)")

    def file_path(self, rel: str) -> Path:
        rel = unquote(rel)
        if not SERVED_FILES.match(rel) or ".." in Path(rel).parts:
            raise BadRequest(f"not a servable file: {rel!r}", 404)
        p = (self.root / rel).resolve()
        if not p.is_relative_to(self.root) or not p.is_file():
            raise BadRequest(f"no such file: {rel!r}", 404)
        return p


def make_handler(app: App):
    class Handler(BaseHTTPRequestHandler):
        server_version = "shelftote-annotate"

        def log_message(self, fmt, *args):  # quiet; errors go to the client as JSON
            pass

        def _send(self, status: int, body: bytes, ctype: str) -> None:
            self.send_response(status)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def _json(self, obj, status: int = 200) -> None:
            self._send(status, json.dumps(obj).encode(), "application/json")

        def _error(self, status: int, message: str) -> None:
            self._json({"error": message}, status)

        def _file(self, path: Path) -> None:
            ctype = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
            if path.suffix == ".js":
                ctype = "text/javascript"
            self._send(200, path.read_bytes(), ctype)

        def _check_host(self) -> None:
            host = self.headers.get("Host")  # browsers always send it; a rebinding page's names another host
            if app.hosts and host is not None and host not in app.hosts:
                raise BadRequest("unknown Host (the annotator answers only to its own address)", 403)

        def _check_write(self) -> None:
            origin = self.headers.get("Origin")
            if origin is not None and origin not in {f"http://{h}" for h in app.hosts}:
                raise BadRequest(f"cross-site request from {origin!r} refused", 403)
            if self.headers.get("Content-Type", "").split(";")[0].strip().lower() != "application/json":
                raise BadRequest("writes need Content-Type: application/json", 415)
            if not secrets.compare_digest(self.headers.get("X-Shelftote-Token", ""), app.token):
                raise BadRequest("missing or wrong X-Shelftote-Token (reload the page)", 403)

        def do_GET(self):
            try:
                self._check_host()
                self._get()
            except BadRequest as e:
                self._error(e.status, str(e))
            except InputError as e:  # a damaged file of the dataset being served: named, in one line
                self._error(500, e.line())
            except (BrokenPipeError, ConnectionResetError):
                pass
            except Exception as e:  # never drop the connection: the client gets the reason
                self._error(500, f"{type(e).__name__}: {e}")

        def do_POST(self):
            try:
                self._check_host()
                self._check_write()
                try:
                    n = int(self.headers.get("Content-Length", "0"))
                except ValueError:
                    raise BadRequest("Content-Length is not a number") from None
                if n < 0:
                    raise BadRequest("Content-Length is negative")
                if n > MAX_BODY:
                    raise BadRequest("request body too large", 413)
                try:
                    body = json.loads(self.rfile.read(n) or b"{}")
                except json.JSONDecodeError as e:
                    raise BadRequest(f"body is not JSON ({e.msg})") from None
                except RecursionError:
                    raise BadRequest("body is nested too deeply") from None
                if not isinstance(body, dict):
                    raise BadRequest("body must be a JSON object")
                self._post(body)
            except BadRequest as e:
                self._error(e.status, str(e))
            except InputError as e:  # a damaged file of the dataset being served: named, in one line
                self._error(500, e.line())
            except (BrokenPipeError, ConnectionResetError):
                pass
            except Exception as e:  # never drop the connection: the client gets the reason
                self._error(500, f"{type(e).__name__}: {e}")

        def _get(self):
            url = urlparse(self.path)
            path, q = url.path, parse_qs(url.query)
            if path in STATIC:
                return self._file(WEB / STATIC[path])
            if path.startswith("/vendor/three/"):
                rel = path[len("/vendor/three/"):]
                three = frontend.find()
                if three is None:
                    raise BadRequest(front_end_problem(), 404)
                p = (three / rel).resolve()
                if not (rel in frontend.FILES and p.is_relative_to(three.resolve()) and p.is_file()):
                    raise BadRequest(f"no such library file: {rel!r}", 404)
                return self._file(p)
            if path.startswith("/files/"):
                return self._file(app.file_path(path[len("/files/"):]))
            if path == "/api/info":
                return self._json({"scenes": app.scenes is not None, "affordance": app.affordance is not None,
                                   "root": str(app.root), "token": app.token})
            m = re.fullmatch(r"/api/scene/(\w+)/(\d+)(/cloud)?", path)
            if path == "/api/scenes":
                return self._json(self._scenes().scenes())
            if m:
                split, sid = m.group(1), int(m.group(2))
                if m.group(3):
                    stride = int(q.get("stride", ["4"])[0]) if q.get("stride", ["4"])[0].isdigit() else 4
                    return self._send(200, self._scenes().cloud(split, sid, stride), "application/octet-stream")
                return self._json(self._scenes().scene(split, sid))
            m = re.fullmatch(r"/api/model/(\d+)", path)
            if m:
                return self._json(self._scenes().model(int(m.group(1))))
            if path == "/api/affordance":
                return self._json(self._aff().items())
            m = re.fullmatch(r"/api/affordance/(suction|grasp)/([\w.-]+)/labels", path)
            if m:
                return self._send(200, self._aff().overlay(m.group(1), m.group(2)), "image/png")
            raise BadRequest(f"no such endpoint: GET {path}", 404)

        def _post(self, body: dict):
            path = urlparse(self.path).path
            m = re.fullmatch(r"/api/scene/(\w+)/(\d+)/(pose|undo)", path)
            if m:
                split, sid, action = m.group(1), int(m.group(2)), m.group(3)
                if action == "undo":
                    return self._json(self._scenes().undo(split, sid))
                if not isinstance(body.get("index"), int) or isinstance(body.get("index"), bool):
                    raise BadRequest("pose needs an integer 'index'")
                return self._json(self._scenes().set_pose(split, sid, body["index"], body.get("obj_to_world")))
            m = re.fullmatch(r"/api/affordance/(suction|grasp)/([\w.-]+)", path)
            if m:
                return self._json(self._aff().save(m.group(1), m.group(2), body.get("strokes")))
            raise BadRequest(f"no such endpoint: POST {path}", 404)

        def _scenes(self) -> SceneStore:
            if app.scenes is None:
                raise BadRequest("this folder is not a canonical dataset", 404)
            return app.scenes

        def _aff(self) -> AffordanceStore:
            if app.affordance is None:
                raise BadRequest("this folder has no ARC affordance images", 404)
            return app.affordance

    return Handler


def serve(root: Path, host: str = "127.0.0.1", port: int = 8765) -> ThreadingHTTPServer:
    """A started server (in a daemon thread); `.server_address` tells the port when `port` = 0."""
    app = App(root)
    httpd = ThreadingHTTPServer((host, port), make_handler(app))
    port = httpd.server_address[1]
    names = {host, "localhost", "127.0.0.1"} if host in ("127.0.0.1", "localhost", "::1") else {host}
    app.hosts = {f"{h}:{port}" for h in names} | ({f"[::1]:{port}"} if host == "::1" else set())
    httpd.daemon_threads = True
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    return httpd
