"""``vinedesign serve [DESIGN]``: the live design page on a local web server.

It serves on the loopback address by default (``--host`` to listen elsewhere, ``--port 0`` for
any free port), prints the address once it listens, and stops cleanly on Ctrl-C. The server is
uvicorn running the Starlette app of :mod:`vinedesign.web.app`; both come with the ``web`` extra.
"""

from __future__ import annotations

import argparse
import json
import sys

from vinedesign.commands.common import add_design_arguments
from vinedesign.errors import InputError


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
    app = create_app(args.design, args.root, warm=True)  # a bad design stops here, with the loader's message
    config = uvicorn.Config(app, host=args.host, port=args.port, log_level="warning", lifespan="off")
    server = uvicorn.Server(config)

    original = server.startup

    async def startup(sockets=None):
        await original(sockets)
        for s in server.servers:
            for sock in s.sockets:
                host, port = sock.getsockname()[:2]
                shown = f"[{host}]" if ":" in host else host
                if args.json:
                    print(json.dumps({"url": f"http://{shown}:{port}/", "design_hash": app.state.server.base.hash}),
                          flush=True)
                else:
                    print(f"vinedesign serve: design {app.state.server.base.hash} at http://{shown}:{port}/ "
                          "(Ctrl-C stops)", flush=True)

    server.startup = startup
    try:
        server.run()  # uvicorn turns SIGINT / SIGTERM into a graceful shutdown
    except KeyboardInterrupt:
        pass
    except SystemExit:  # uvicorn's way of saying it could not listen (reported below)
        pass
    finally:
        app.state.server.close()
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
