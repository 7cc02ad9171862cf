"""``python -m t2mlab.ablation SPEC.toml [--workers K] [--executor local|slurm|submitit-local] ...``.

The same as ``python -m t2mlab ablate`` (``t2mlab.ablation.runner.cli_ablate``); usable on its own.
"""

from __future__ import annotations

import argparse
import sys

from t2mlab.errors import T2MLabError


def main(argv=None) -> int:
    from t2mlab.ablation.runner import add_cli_arguments, cli_ablate_args

    parser = argparse.ArgumentParser(prog="python -m t2mlab.ablation", description="Run or resume an ablation grid.")
    add_cli_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return cli_ablate_args(args)
    except T2MLabError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
