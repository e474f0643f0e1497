"""``python -m skelgrasp.sim``: the ``skelgrasp sim`` subcommand on its own."""

import argparse
import sys

from skelgrasp.errors import InputError
from skelgrasp.sim.cli import add_arguments, run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m skelgrasp.sim",
                                     description="simulated pick-and-place benchmark")
    add_arguments(parser)
    try:
        return run(parser.parse_args(argv))
    except InputError as err:
        print(f"skelgrasp sim: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
