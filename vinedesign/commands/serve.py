"""``vinedesign serve [DESIGN]``: the live design page on a local web server.

It serves on the loopback address by default (``--host`` to listen elsewhere, ``--port 0`` for
any free port) and prints the address once it listens, with the session token made at this
start (``http://127.0.0.1:PORT/?token=...``; :mod:`vinedesign.web.gate` refuses requests without
it, from another origin or to another host name). Ctrl-C, SIGTERM and SIGHUP all stop it
cleanly (exit 0): the check worker is stopped before the command returns, and the worker also
ends by itself if the server is killed outright (:mod:`vinedesign.lifetime`). The server is
uvicorn running the Starlette app of :mod:`vinedesign.web.app`; both come with the ``web`` extra.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys

from vinedesign.commands.common import add_design_arguments
from vinedesign.errors import InputError
from vinedesign.lifetime import STOP_SIGNALS, stop_on_signals
from vinedesign.web.gate import Door


def run(args: argparse.Namespace) -> int:
    try:
        import uvicorn

        from vinedesign.web.app import create_app
    except ImportError as exc:
        raise InputError(f"vinedesign serve needs the web extra ({exc.name} is not installed); valid: "
                         "pip install 'vinedesign[web]'") from None
    if args.overrides:
        raise InputError("--set: the page changes values itself; valid: serve DESIGN, then change them on the page")
    if not 0 <= args.port <= 65535:
        raise InputError(f"--port = {args.port}: valid: 0 (any free port) to 65535")
    with stop_on_signals():  # SIGTERM / SIGHUP while the design is built unwind like Ctrl-C
        return _serve(args, uvicorn, create_app)


class _Stoppable:
    """uvicorn's Server with SIGHUP handled like SIGINT and SIGTERM (a graceful shutdown), and
    without uvicorn's re-raising of the signal once shut down: that re-raise ends the process by
    the signal's default action before this command can stop its check worker."""

    @staticmethod
    def server(uvicorn, config):
        class Server(uvicorn.Server):
            @contextlib.contextmanager
            def capture_signals(self):
                handled = (signal.SIGINT,) + STOP_SIGNALS
                old = {s: signal.signal(s, self.handle_exit) for s in handled}
                try:
                    yield
                finally:
                    for s, h in old.items():
                        signal.signal(s, h)

        return Server(config)


def _serve(args, uvicorn, create_app) -> int:
    door = Door(hosts=() if args.host in ("0.0.0.0", "::", "") else (f"[{args.host}]" if ":" in args.host else args.host,))
    app = None
    try:
        app = create_app(args.design, args.root, warm=True, door=door)  # a bad design stops here, with its message
        return _listen(args, uvicorn, app, door)
    except KeyboardInterrupt:  # Ctrl-C, SIGTERM or SIGHUP before the server listened
        print("vinedesign serve: stopped", file=sys.stderr)
        return 0
    finally:
        if app is not None:
            app.state.server.close()


def _listen(args, uvicorn, app, door) -> int:
    config = uvicorn.Config(app, host=args.host, port=args.port, log_level="warning", lifespan="off")
    server = _Stoppable.server(uvicorn, config)

    original = server.startup

    async def startup(sockets=None):
        await original(sockets)
        for s in server.servers:
            for sock in s.sockets:
                host, port = sock.getsockname()[:2]
                door.port = port  # from now on the Host header must name this port
                url = door.url(host, port)
                if args.json:
                    print(json.dumps({"url": url, "design_hash": app.state.server.base.hash}), flush=True)
                else:
                    print(f"vinedesign serve: design {app.state.server.base.hash} at {url} (Ctrl-C stops)", flush=True)

    server.startup = startup
    try:
        server.run()  # SIGINT / SIGTERM / SIGHUP: a graceful shutdown (see _Stoppable)
    except SystemExit:  # uvicorn's way of saying it could not listen (reported below)
        pass
    if not server.started:
        raise InputError(f"--host {args.host} --port {args.port}: the server could not listen there; valid: a free "
                         "port (or --port 0) on an address of this machine")
    print("vinedesign serve: stopped", file=sys.stderr)
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("serve",
                       description="Serve the design page for DESIGN: a control for every key, the prediction, the "
                                   "assembly in 3D in every state of the wrinkle cycle, the check, a plan view and "
                                   "downloads. Listens on 127.0.0.1 unless --host says otherwise.")
    add_design_arguments(p, calibration=False)
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1, this machine only)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000; 0 picks a free one)")
    p.add_argument("--root", default=None, metavar="DIR",
                   help="project folder the page may save designs into (default: the current folder)")
    p.add_argument("--json", action="store_true", help="print the address as one JSON object {url, design_hash}")
    p.set_defaults(func=run)
