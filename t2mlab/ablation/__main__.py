"""``python -m t2mlab.ablation SPEC.toml [--workers K] [--executor local|slurm|submitit-local] ...``.

The same as ``python -m t2mlab ablate`` (``t2mlab.ablation.runner.cli_ablate``); usable on its own.
"""

from __future__ import annotations

import argparse
import sys

from t2mlab.errors import T2MLabError


def build_parser() -> argparse.ArgumentParser:
    from t2mlab.ablation.runner import EXECUTORS

    p = argparse.ArgumentParser(prog="python -m t2mlab.ablation", description="Run or resume an ablation grid.")
    p.add_argument("spec", help="the grid spec, e.g. ablations/quick.toml")
    p.add_argument("--workers", type=int, default=None, help="parallel local workers (default: the spec's)")
    p.add_argument("--executor", choices=EXECUTORS, default="local",
                   help="local processes, SLURM through submitit, or submitit's local executor")
    p.add_argument("--out", default=None, help="results folder (default: the spec's out)")
    p.add_argument("--work", default=None, help="trained stages and run folders (default: $T2MLAB_CACHE/ablation)")
    p.add_argument("--threads", type=int, default=None, help="torch threads per task (default: cores // workers)")
    p.add_argument("--no-progress", action="store_true", help="log lines instead of progress bars")
    return p


def main(argv=None) -> int:
    from t2mlab.ablation.runner import cli_ablate

    args = build_parser().parse_args(argv)
    try:
        return cli_ablate(args.spec, args.workers, args.executor, out=args.out, work=args.work,
                          threads=args.threads, progress=not args.no_progress)
    except T2MLabError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
