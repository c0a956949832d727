"""``assetgen review --serve``: a local HTTP server for a bake's review page (browsers load module scripts, and so
the 3D player, only over HTTP). It listens on 127.0.0.1 only, serves files inside the bake folder and nothing
above it, answers byte ranges (an ``<audio>`` element seeks with them) and takes a reviewer's marks as a POST to
``/review.json``."""
from __future__ import annotations

import json
import posixpath
import re
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import unquote, urlsplit

from ..errors import AssetgenError, ReviewError
from .lines import read_manifest
from .marks import MARKS_FILE, set_mark

HOST = "127.0.0.1"
DEFAULT_PORT = 8765
MAX_POST_BYTES = 64 * 1024
TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8", ".mjs": "text/javascript; charset=utf-8",
         ".css": "text/css; charset=utf-8", ".json": "application/json", ".glb": "model/gltf-binary",
         ".gltf": "model/gltf+json", ".bin": "application/octet-stream", ".wav": "audio/wav", ".mp3": "audio/mpeg",
         ".png": "image/png", ".jpg": "image/jpeg", ".webp": "image/webp", ".mp4": "video/mp4", ".usda": "text/plain",
         ".txt": "text/plain; charset=utf-8"}
RANGE = re.compile(r"^bytes=(\d*)-(\d*)$")


@dataclass(frozen=True)
class ServeOptions:
    """``port``: None tries 8765, then any free port; 0 takes any free port; another number that one."""

    port: int | None = None


class ReviewServer(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True  # restart at once after Ctrl-C (Linux still refuses a second server on a busy port)

    def __init__(self, bake: Path, port: int):
        self.bake = bake.resolve()
        super().__init__((HOST, port), ReviewHandler)

    @property
    def url(self) -> str:
        """The page's address."""
        return f"http://{HOST}:{self.server_address[1]}/review/index.html"


def serve_review(bake: Path | str, options: ServeOptions = ServeOptions()) -> ReviewServer:
    """A server for the bake at ``bake``, bound and ready: call ``serve_forever()`` (``shutdown()`` from another
    thread, then ``server_close()``).

    Raises
    ------
    ReviewError
        When ``bake`` is not a bake folder, or the port asked for is taken.
    """
    bake = Path(bake)
    read_manifest(bake)
    ports = [DEFAULT_PORT, 0] if options.port is None else [options.port]
    for port in ports:
        try:
            return ReviewServer(bake, port)
        except OSError as error:
            if port == ports[-1]:
                raise ReviewError(f"127.0.0.1:{port}: cannot listen ({error.strerror or error}); pass another --port "
                                  "(0 picks a free one)") from None
    raise AssertionError("unreachable")


class ReviewHandler(BaseHTTPRequestHandler):
    server: ReviewServer
    server_version = "assetgen-review"
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args) -> None:  # noqa: A002 - the base class's name
        pass  # the terminal shows the URL and the marks, not every request

    # -- GET / HEAD: files inside the bake folder ---------------------------------------------------------------
    def do_GET(self) -> None:
        self._send_file(body=True)

    def do_HEAD(self) -> None:
        self._send_file(body=False)

    def _send_file(self, body: bool) -> None:
        if not self._host_ok():
            return
        path = urlsplit(self.path).path
        if path in ("", "/", "/review", "/review/"):
            self.send_response(HTTPStatus.FOUND)
            self.send_header("Location", "/review/index.html")
            self.send_header("Content-Length", "0")
            self.end_headers()
            return
        file = self.resolve(path)
        if file is None and path == f"/{MARKS_FILE}":  # no marks yet
            return self._send_json(HTTPStatus.OK, {"schema_version": 1, "marks": {}})
        if file is None:
            return self._error(HTTPStatus.NOT_FOUND, f"{path}: no such file in the bake folder")
        size = file.stat().st_size
        start, end = 0, size - 1
        ranged = self.headers.get("Range")
        if ranged:
            match = RANGE.match(ranged.strip())
            if match is None or (not match[1] and not match[2]):
                return self._error(HTTPStatus.REQUESTED_RANGE_NOT_SATISFIABLE, "one byte range, bytes=A-B, is served", size=size)
            if match[1]:
                start, end = int(match[1]), min(int(match[2]) if match[2] else size - 1, size - 1)
            else:  # the last N bytes
                start = max(0, size - int(match[2]))
            if start > end or start >= size:
                return self._error(HTTPStatus.REQUESTED_RANGE_NOT_SATISFIABLE, "the range is outside the file", size=size)
        self.send_response(HTTPStatus.PARTIAL_CONTENT if ranged else HTTPStatus.OK)
        self.send_header("Content-Type", TYPES.get(file.suffix.lower(), "application/octet-stream"))
        self.send_header("Content-Length", str(end - start + 1))
        self.send_header("Accept-Ranges", "bytes")
        self.send_header("Cache-Control", "no-cache")  # a re-bake rewrites the clip files in place
        if ranged:
            self.send_header("Content-Range", f"bytes {start}-{end}/{size}")
        self.end_headers()
        if not body:
            return
        with open(file, "rb") as handle:
            handle.seek(start)
            left = end - start + 1
            while left > 0:
                chunk = handle.read(min(left, 1 << 20))
                if not chunk:
                    break
                try:
                    self.wfile.write(chunk)
                except (BrokenPipeError, ConnectionResetError):  # the browser gave up on a media request
                    return
                left -= len(chunk)

    def resolve(self, url_path: str) -> Path | None:
        """The file a URL path names inside the bake folder, or None: ``..`` segments, absolute or drive paths,
        hidden files (the bake's own bookkeeping) and links leading out of the folder are refused."""
        path = unquote(url_path)
        if "\x00" in path or "\\" in path:
            return None
        parts = [p for p in path.split("/") if p]
        if any(p in (".", "..") or p.startswith(".") or ":" in p for p in parts) or not parts:
            return None
        candidate = (self.server.bake / posixpath.join(*parts)).resolve()
        try:
            candidate.relative_to(self.server.bake)
        except ValueError:
            return None
        return candidate if candidate.is_file() else None

    # -- POST /review.json: one mark --------------------------------------------------------------------------
    def do_POST(self) -> None:
        if not self._host_ok():
            return
        if urlsplit(self.path).path != f"/{MARKS_FILE}":
            return self._error(HTTPStatus.NOT_FOUND, f"POST only to /{MARKS_FILE}")
        if not (self.headers.get("Content-Type") or "").startswith("application/json"):
            return self._error(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, "send the mark as application/json")
        try:
            length = int(self.headers.get("Content-Length") or -1)
        except ValueError:
            length = -1
        if not 0 <= length <= MAX_POST_BYTES:
            return self._error(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, f"a mark is at most {MAX_POST_BYTES} bytes")
        try:
            mark = json.loads(self.rfile.read(length))
            if not isinstance(mark, dict) or not isinstance(mark.get("id"), str):
                raise ValueError("not {id, status, note}")
            document = set_mark(self.server.bake, read_manifest(self.server.bake), mark["id"], mark.get("status"),
                                mark.get("note") or "")
        except (ValueError, UnicodeDecodeError) as error:
            return self._error(HTTPStatus.BAD_REQUEST, f"the mark is not JSON {{id, status, note}} ({error})")
        except AssetgenError as error:
            return self._error(HTTPStatus.BAD_REQUEST, str(error))
        self._send_json(HTTPStatus.OK, document)

    def _host_ok(self) -> bool:
        """Requests must name this server (127.0.0.1 or localhost at its port), so a page elsewhere that rebinds a
        name to 127.0.0.1 cannot read the bake or post marks; a POST from another origin is refused too."""
        port = self.server.server_address[1]
        allowed = {f"127.0.0.1:{port}", f"localhost:{port}"}
        origin = self.headers.get("Origin")
        if self.headers.get("Host") not in allowed or (origin is not None and origin.split("://", 1)[-1] not in allowed):
            self._error(HTTPStatus.FORBIDDEN, "this server answers only its own pages at 127.0.0.1")
            return False
        return True

    def _error(self, status: HTTPStatus, message: str, size: int | None = None) -> None:
        self.close_connection = True  # a refused request's body may still be unread
        self._send_json(status, {"error": message}, extra={"Content-Range": f"bytes */{size}"} if size is not None else None)

    def _send_json(self, status: HTTPStatus, document: dict, extra: dict | None = None) -> None:
        data = (json.dumps(document, ensure_ascii=False) + "\n").encode("utf-8")
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.send_header("Cache-Control", "no-cache")
        for key, value in (extra or {}).items():
            self.send_header(key, value)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(data)

