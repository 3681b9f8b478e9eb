"""``egodist`` command: dispatches to one module per subcommand."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# Each module has register(subparsers) -> argparse.ArgumentParser whose defaults set func(args) -> int.
COMMAND_MODULES = [
    "egodist.cli.estimate",
    "egodist.cli.collect",
    "egodist.cli.fit",
    "egodist.cli.analyze",
    "egodist.cli.align",
    "egodist.cli.report",
    "egodist.cli.models",
    "egodist.cli.scene",
    "egodist.cli.run",
]

EPILOG = """examples:
  egodist estimate photo.jpg --hfov 60 --annotate out/
  egodist estimate frames/ --camera xtion-pro --out people.jsonl --csv people.csv
  egodist run video.mp4 --hfov 60 --out tracks.jsonl --video-out annotated.mp4
  egodist scene photo.jpg --hfov 60 --camera-height 1.2 --plot birdseye/
  egodist collect recording.bag --out samples.csv
  egodist fit corridor.csv --out cam.json       (then: egodist align cam.json lab.csv)
  egodist analyze lab.csv ; egodist report corridor.csv lab.csv --out report/
  egodist <command> --help      (each command has its own examples)
"""


def build_parser() -> argparse.ArgumentParser:
    from egodist import __version__

    parser = argparse.ArgumentParser(
        prog="egodist",
        description="Distance from a robot's RGB camera to every person in view.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"egodist {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("egodist: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader of our stdout went away (`egodist ... | head`): stop quietly, as Unix tools do.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
