"""The `frobot` command."""
from __future__ import annotations

import argparse
import sys


def _plant_build(args: argparse.Namespace) -> int:
    from plant.build import DEFAULT_OUT, BuildError, build_fmus

    try:
        build_fmus(args.out or DEFAULT_OUT, quiet=False)
    except BuildError as e:
        print(f"frobot plant build: {e}", file=sys.stderr)
        return 1
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="frobot", description="FroBot co-simulation")
    sub = parser.add_subparsers(dest="command", required=True)

    plant = sub.add_parser("plant", help="the FroBot FMU")
    plant_sub = plant.add_subparsers(dest="plant_command", required=True)
    build = plant_sub.add_parser("build", help="build FroBot.fmu (FMI 3.0) and FroBot-fmi2.fmu (FMI 2.0)")
    build.add_argument("--out", help="output folder (default: plant/build)")
    build.set_defaults(func=_plant_build)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
