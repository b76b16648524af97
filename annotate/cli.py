"""`shelftote annotate DATASET [--port P] [--host H]`."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def _port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"must be 0-65535, got {v}")
    return v


def main(argv: list[str]) -> int:
    from shelftote.errors import InputError

    from .server import front_end_problem, serve

    p = argparse.ArgumentParser(prog="shelftote annotate", description="Local web tools: a 6D pose annotator for "
                                "canonical datasets and an affordance painter for ARC 2017 layout folders.")
    p.add_argument("dataset")
    p.add_argument("--port", type=_port, default=8765, help="TCP port, 0-65535 (0: any free one)")
    p.add_argument("--host", default="127.0.0.1", help="listen address (loopback by default)")
    a = p.parse_args(argv)
    problem = front_end_problem()
    if problem:
        raise InputError(None, problem)
    try:
        httpd = serve(Path(a.dataset), a.host, a.port)
    except OSError as e:
        raise InputError(None, f"cannot listen on {a.host}:{a.port} ({e.strerror or e})") from None
    host, port = httpd.server_address[:2]
    print(f"shelftote annotate: http://{host}:{port}/  (Ctrl-C to stop)", flush=True)
    import ipaddress

    if not ipaddress.ip_address(host).is_loopback:
        print(f"note: listening on {host}, not loopback: whoever reaches this machine on port {port} can read the "
              "dataset and write its labels", file=sys.stderr, flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        httpd.shutdown()
        print("stopped", file=sys.stderr)
    return 0
