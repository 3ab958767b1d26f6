"""A meshcat server on loopback, started in a child process, with a chosen or a free web port.

meshcat's own launcher (``meshcat.Visualizer()``) always searches for a free port from 7000 and prints
to stdout; this module starts the same server (:class:`meshcat.servers.zmqserver.ZMQWebSocketBridge`)
in a child process, on ``127.0.0.1`` and on the port asked for, and reports a port already in use as an
error instead of silently taking another one.

>>> with MeshcatServer(port=None) as server:      # a free port
...     vis = server.visualizer()                 # a meshcat.Visualizer connected to it
...     server.web_url                            # 'http://127.0.0.1:7000/static/'

Run as a module (``python -m servo.viewer.server --port P``) it is the child process: it prints
``zmq_url=...`` and ``web_url=...`` (or ``error=...``) on stdout and serves until killed.
"""

from __future__ import annotations

import contextlib
import io
import os
import selectors
import subprocess
import sys
import time

from ..errors import ServoError

HOST = "127.0.0.1"


class ViewerError(ServoError):
    """The viewer cannot run: the meshcat server does not start, or its port is already in use."""


class MeshcatServer:
    """A meshcat server in a child process on loopback; a context manager that stops it on exit.

    Parameters
    ----------
    port:
        Web (HTTP/websocket) port, or None for the first free port from 7000.
    host:
        The address both the web and the zmq server bind; loopback unless asked otherwise (the
        server has no authentication: anyone who reaches it can read and change the scene).
    startup_timeout_s:
        How long to wait for the server to report its addresses.

    Attributes
    ----------
    web_url:
        The address to open in a browser, ``http://127.0.0.1:PORT/static/``.
    zmq_url:
        The address meshcat clients send commands to.
    """

    def __init__(self, port: int | None = None, startup_timeout_s: float = 20.0, host: str = HOST):
        if port is not None and not 0 < int(port) < 65536:
            raise ViewerError(f"port {port} is not a TCP port; give a number between 1 and 65535")
        self.port = None if port is None else int(port)
        self.host = str(host)
        self.startup_timeout_s = float(startup_timeout_s)
        self.process: subprocess.Popen | None = None
        self.web_url: str | None = None
        self.zmq_url: str | None = None

    # ------------------------------------------------------------------ life cycle
    def start(self) -> MeshcatServer:
        args = [sys.executable, "-u", "-m", "servo.viewer.server"]
        if self.port is not None:
            args += ["--port", str(self.port)]
        if self.host != HOST:
            args += ["--host", self.host]
        self.process = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        stdin=subprocess.DEVNULL, start_new_session=True,
                                        env=dict(os.environ))
        found: dict[str, str] = {}
        deadline = time.monotonic() + self.startup_timeout_s
        selector = selectors.DefaultSelector()
        selector.register(self.process.stdout, selectors.EVENT_READ)
        fd = self.process.stdout.fileno()
        pending = b""
        try:
            while not {"zmq_url", "web_url"} <= found.keys():
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not selector.select(timeout=remaining):
                    self.stop()
                    raise ViewerError(f"the meshcat server did not start within "
                                      f"{self.startup_timeout_s:g} s; check that the 'meshcat' package "
                                      "is installed and working")
                chunk = os.read(fd, 4096)
                if not chunk:
                    self.process.wait(timeout=5)
                    err = self.process.stderr.read().decode("utf-8", "replace").strip().splitlines()
                    self.stop()
                    raise ViewerError("the meshcat server exited at start"
                                      + (f": {err[-1]}" if err else ""))
                pending += chunk
                *lines, pending = pending.split(b"\n")
                for raw in lines:
                    key, _, value = raw.decode("utf-8", "replace").strip().partition("=")
                    if key == "error":
                        self.stop()
                        raise ViewerError(value)
                    if key in ("zmq_url", "web_url"):
                        found[key] = value
        finally:
            selector.close()
        self.zmq_url, self.web_url = found["zmq_url"], found["web_url"]
        return self

    def stop(self) -> None:
        """Stop the server process (the one this object started) and wait for it."""
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self.process is not None:
            for stream in (self.process.stdout, self.process.stderr):
                if stream:
                    stream.close()

    def __enter__(self) -> MeshcatServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------------ clients
    def visualizer(self):
        """A :class:`meshcat.Visualizer` connected to this server (meshcat's greeting is swallowed)."""
        import meshcat

        if self.zmq_url is None:
            raise ViewerError("the meshcat server is not started; use 'with MeshcatServer() as server:'")
        with contextlib.redirect_stdout(io.StringIO()):
            return meshcat.Visualizer(zmq_url=self.zmq_url)


def _loopback_bridge(host: str, port: int | None):
    """meshcat's ``ZMQWebSocketBridge`` with its web server bound to ``host`` only.

    meshcat binds its zmq socket to ``host`` but starts the web server with ``app.listen(port)``,
    which tornado binds to every interface (0.0.0.0 and [::]). The subclass passes ``address=host``.
    """
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class LoopbackBridge(ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kwargs: listen(port, address=self.host, **kwargs)
            return app

    return LoopbackBridge(host=host, port=port)


def _exit_with_parent(bridge, parent_pid: int, period_s: float = 0.5) -> None:
    """Stop the bridge's loop once ``parent_pid`` is gone (the child runs in its own session, so a
    parent killed by a signal it does not handle would otherwise leave the server listening)."""
    import tornado.ioloop

    def check() -> None:
        if os.getppid() != parent_pid:
            bridge.ioloop.stop()

    tornado.ioloop.PeriodicCallback(check, period_s * 1000.0).start()


def _serve(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description="meshcat server on loopback")
    parser.add_argument("--port", type=int, default=None)
    parser.add_argument("--host", default=HOST)
    args = parser.parse_args(argv)
    parent_pid = os.getppid()
    try:
        bridge = _loopback_bridge(args.host, args.port)
    except OSError as exc:
        print(f"error=port {args.port} on {args.host} is already in use ({exc.strerror}); "
              "choose another with --port, or leave --port out to take a free one", flush=True)
        return 3
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    _exit_with_parent(bridge, parent_pid)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":  # pragma: no cover - the child process
    sys.exit(_serve())
