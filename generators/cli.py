"""The `generators` command line: list, describe and run registered generators.

Generators register as entry points of the group `shelftote.generators` (name -> a class following
`shelftote.protocol.Generator`: `describe()`, `parse(argv) -> the generation to run`), so third-party packages
can add their own. `run` checks the arguments and config first, then for a usable Vulkan device before starting
anything that renders, and stops at once with what to install when there is none.
"""

from __future__ import annotations

import argparse
import importlib.metadata as md
import sys

from shelftote import protocol
from shelftote.errors import InputError, exit_status

GROUP = "shelftote.generators"


def registry() -> dict[str, md.EntryPoint]:
    return {ep.name: ep for ep in md.entry_points(group=GROUP)}


def _load(name: str):
    reg = registry()
    if name not in reg:
        known = ", ".join(sorted(reg)) or "none installed"
        raise InputError(None, f"unknown generator {name!r} (known: {known})")
    gen = reg[name].load()
    protocol.check(gen, protocol.Generator, f"generator {name!r} ({reg[name].value})")
    return gen


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="generators", description="Labeled data from SAPIEN / ManiSkill.")
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="registered generators")
    s = sub.add_parser("describe", help="what a generator makes and its options")
    s.add_argument("name", help="a generator (generators list)")
    s = sub.add_parser("run", help="run a generator")
    s.add_argument("name", help="a generator (generators list)")
    s.add_argument("rest", nargs=argparse.REMAINDER, help="its options (generators run NAME --help)")
    a = p.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        if a.command == "list":
            reg = registry()
            if not reg:
                print("no generators installed")
            for name in sorted(reg):
                print(f"{name:<14} {getattr(reg[name].load(), 'summary', '')}")
            return 0
        gen = _load(a.name)
        if a.command == "describe":
            print(gen.describe())
            return 0
        import json

        print(json.dumps(_checked_job(gen, a.rest)()))
        return 0
    except (InputError, OSError, KeyboardInterrupt) as e:
        return exit_status("generators", e, "the scene or file being written was removed; run it again to resume")


def generate(name: str, **params):
    """`shelftote.generate(NAME, **params)` (shelftote/api.py): `generators run NAME ...` in this process; returns
    the summary the command prints. A problem with the input raises InputError (the command's one-line errors)."""
    from shelftote.api import argv_of

    return _checked_job(_load(name), argv_of(params))()


def _checked_job(gen, argv: list[str]):
    """The generation `gen.parse(argv)` returns, once its arguments and config are checked and, for a generator
    that renders, a usable Vulkan device found (the arguments first: their errors are not hidden by the probe)."""
    job = gen.parse(argv)
    if protocol.optional(gen, "needs_render"):
        from shelftote.doctor import VULKAN_HELP, vulkan_status

        ok, detail = vulkan_status()
        if not ok:
            raise InputError(None, f"no usable Vulkan device ({detail}); {VULKAN_HELP}")
    return job


def entry() -> None:
    """Console-script entry: like main(), but leaves with os._exit once output is flushed, because SAPIEN on
    lavapipe can crash in interpreter teardown after a successful run."""
    import os

    rc = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(rc)


if __name__ == "__main__":
    entry()
