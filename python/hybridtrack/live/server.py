"""The poses on a local HTTP endpoint while tracking runs (loopback by default).

``GET /poses``: a stream of JSON lines (``application/x-ndjson``). The first line is
``{"type": "hello", "joint_names": [...15], "dof_names": [...25], "units": "mm", "fps": F}``;
each further line is one tracked instant::

    {"type": "pose", "frame": 12, "time": 1765791234.567, "latency_ms": 48.1,
     "cameras": ["C1", ...], "joints": [[x, y, z], ...15], "pose": [...25],
     "distance": 41.3, "lost": false}

``time``: Unix time when the pose was made; ``latency_ms``: from the instant's last image to the
pose; ``joints`` in world millimetres (z up), ``pose`` the 25 DoF (mm, radians) in ``dof_names``
order; ``distance`` D of the estimate; a line with ``lost`` true holds a prediction (or NaN,
written ``null``, before the person is first found). ``GET /latest``: the newest pose line alone;
``GET /stats``: the live figures; ``GET /overlay.mjpg``: an MJPEG stream of the cameras with the
estimate drawn in. A slow client loses its oldest lines, it never slows the tracker.
"""

from __future__ import annotations

import json
import queue
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from ..errors import InputDataError

_BOUNDARY = "hybridtrackframe"


class _Handler(BaseHTTPRequestHandler):
    server_version = "hybridtrack-live"

    def log_message(self, *args) -> None:  # no request log on stderr
        pass

    def _send(self, code: int, body: bytes, ctype: str = "application/json") -> None:
        self.send_response(code)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Access-Control-Allow-Origin", "*")
        self.end_headers()
        self.wfile.write(body)

    def do_GET(self) -> None:  # noqa: N802 - the http.server name
        hub: PoseServer = self.server.hub  # type: ignore[attr-defined]
        path = self.path.split("?")[0]
        if path == "/latest":
            line = hub.latest
            self._send(200 if line else 204, (line or "").encode())
        elif path == "/stats":
            self._send(200, json.dumps(hub.stats()).encode())
        elif path == "/poses":
            self._stream(hub, hub._pose_clients, "application/x-ndjson", json.dumps(hub.hello).encode() + b"\n")
        elif path == "/overlay.mjpg":
            self._stream(hub, hub._jpeg_clients, f"multipart/x-mixed-replace; boundary={_BOUNDARY}", b"")
        else:
            self._send(404, b'{"error": "try /poses, /latest, /stats or /overlay.mjpg"}')

    def _stream(self, hub, clients: list, ctype: str, first: bytes) -> None:
        q: queue.Queue = queue.Queue(maxsize=hub.client_buffer)
        self.send_response(200)
        self.send_header("Content-Type", ctype)
        self.send_header("Cache-Control", "no-cache")
        self.send_header("Access-Control-Allow-Origin", "*")
        self.end_headers()
        with hub._lock:
            clients.append(q)
        try:
            if first:
                self.wfile.write(first)
                self.wfile.flush()
            while not hub._closing.is_set():
                try:
                    item = q.get(timeout=0.2)
                except queue.Empty:
                    continue
                if item is None:
                    break
                self.wfile.write(item)
                self.wfile.flush()
        except (BrokenPipeError, ConnectionResetError):
            pass
        finally:
            with hub._lock:
                clients.remove(q)


class PoseServer:
    """Serves the poses on ``http://host:port`` from a background thread (``port=0``: a free
    port, see :attr:`url`). ``hello``: the first line of every ``/poses`` stream; ``stats``: a
    callable giving the ``/stats`` document."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, hello: dict | None = None, stats=None,
                 client_buffer: int = 64) -> None:
        self.hello = {"type": "hello", **(hello or {})}
        self.stats = stats or dict
        self.client_buffer = client_buffer
        self.latest: str | None = None
        self._lock = threading.Lock()
        self._closing = threading.Event()
        self._pose_clients: list[queue.Queue] = []
        self._jpeg_clients: list[queue.Queue] = []
        try:
            self._httpd = ThreadingHTTPServer((host, port), _Handler)
        except OSError as exc:
            raise InputDataError(f"cannot serve the poses on {host}:{port} ({exc}); choose another --port "
                                 "(0: any free one) or --no-serve") from None
        self._httpd.daemon_threads = True
        self._httpd.hub = self  # type: ignore[attr-defined]
        self._thread = threading.Thread(target=self._httpd.serve_forever, kwargs={"poll_interval": 0.1},
                                        daemon=True, name="hybridtrack-live-http")
        self._thread.start()

    @property
    def url(self) -> str:
        host, port = self._httpd.server_address[:2]
        return f"http://{host}:{port}"

    @property
    def wants_overlay(self) -> bool:
        return bool(self._jpeg_clients)

    @staticmethod
    def _offer(clients: list, item: bytes) -> None:
        for q in list(clients):
            while True:
                try:
                    q.put_nowait(item)
                    break
                except queue.Full:
                    try:
                        q.get_nowait()  # the client is slow: it loses its oldest line
                    except queue.Empty:
                        pass

    def publish(self, record: dict) -> None:
        """Send one pose line (a dict in the documented format) to every ``/poses`` client."""
        line = json.dumps(record)
        self.latest = line
        with self._lock:
            self._offer(self._pose_clients, line.encode() + b"\n")

    def publish_jpeg(self, jpeg: bytes) -> None:
        part = (f"--{_BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n\r\n").encode() + jpeg + b"\r\n"
        with self._lock:
            self._offer(self._jpeg_clients, part)

    def close(self) -> None:
        """End every stream and stop serving."""
        self._closing.set()
        with self._lock:
            for q in self._pose_clients + self._jpeg_clients:
                try:
                    q.put_nowait(None)
                except queue.Full:
                    pass
        self._httpd.shutdown()
        self._httpd.server_close()
        self._thread.join(timeout=2.0)

    def __enter__(self) -> "PoseServer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["PoseServer"]
