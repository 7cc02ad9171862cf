"""``python -m t2mlab <command>``: the command line (the stable contract of architecture.md).

Each sub-command is a thin wrapper: it parses arguments, calls one library function and
prints a short report. Library imports happen inside the handlers so ``--help`` is instant.
A user's mistake (``T2MLabError``) prints one line and exits with status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

from t2mlab.errors import T2MLabError, one_line_warning


# --------------------------------------------------------------------------- data
def _cmd_data_synth(args) -> int:
    from t2mlab.data.synthetic import cli_data_synth

    return cli_data_synth(args.out, motions=args.motions, seed=args.seed, force=args.force, workers=args.workers)


def _cmd_data_check(args) -> int:
    from t2mlab.data.check import cli_data_check

    from t2mlab.io import check_output_file

    json_out = None if args.json is None else check_output_file(args.json, "--json", (".json",))
    return cli_data_check(args.dir, dataset=args.dataset, json_out=json_out)


# --------------------------------------------------------------------------- representation
def _one_motion(array, path, single_ndim: int, index: int | None, command: str):
    """The one motion ``features``/``joints`` convert: the array itself, or with ``--index K`` motion K
    of a batch as generate writes it (cropped to its length from OUT_lengths.npy when present)."""
    from t2mlab.io import pick_motions

    if command == "joints" and array.ndim == 3 and array.shape[-1] == 3 and array.shape[-2] in (21, 22):
        raise T2MLabError(f"{path} holds joint positions {tuple(array.shape)} (T, J, 3), not features; `joints` "
                          "turns features (T, 263), or (T, 251) for KIT-ML, into joints: to get features from these joints use "
                          f"`python -m t2mlab features {path} --out OUT.npy`.")
    if array.ndim == single_ndim + 1 and index is None:
        raise T2MLabError(f"{path} holds a batch of {array.shape[0]} motions {tuple(array.shape)}; `{command}` converts "
                          f"one: pick it with --index K (0 to {array.shape[0] - 1}; cropped to its length when the "
                          "_lengths.npy generate wrote is beside it).")
    if array.ndim < single_ndim:
        return array  # the converter's own error names the shape it needs
    return pick_motions(array, path, single_ndim, index, what=f"`{command}`")[0]


def _not_the_input(out: Path, inputs, what: str) -> None:
    """Refuse an --out that is one of the command's own input files (it would be overwritten)."""
    for path in inputs:
        if path is not None and Path(path).exists() and Path(out).resolve() == Path(path).resolve():
            raise T2MLabError(f"--out {out} is the input file {path}; pick another name so the {what} are kept.")


def _cmd_features(args) -> int:
    from t2mlab.io import check_output_file, load_npy, save_npy
    from t2mlab.representation import joints_to_features

    args.out = check_output_file(args.out, "--out", (".npy",))
    _not_the_input(args.out, (args.joints, args.tgt_offsets), "joints")
    joints = _one_motion(load_npy(args.joints, "joints"), args.joints, 3, args.index, "features")
    tgt = load_npy(args.tgt_offsets, "target offsets") if args.tgt_offsets else None
    feats = joints_to_features(joints, skeleton=args.skeleton, tgt_offsets=tgt, dtype=args.dtype)
    save_npy(args.out, feats)
    print(f"wrote {args.out}: features {tuple(feats.shape)} {feats.dtype} from joints {tuple(joints.shape)} "
          "(one row fewer: the last frame only gives the velocities of the one before it)")
    if Path(args.joints).resolve().parent.name == "new_joints":
        print("note: a dataset's new_joints/ are recovered from its shipped features, one frame shorter than the "
              "positions the features were extracted from, so these features are not new_joint_vecs/' (a row short "
              "and slightly off); read new_joint_vecs/ for the dataset's own features")
    return 0


def _cmd_joints(args) -> int:
    from t2mlab.io import check_output_file, load_npy, save_npy
    from t2mlab.representation import features_to_joints

    args.out = check_output_file(args.out, "--out", (".npy",))
    _not_the_input(args.out, (args.features,), "features")
    feats = _one_motion(load_npy(args.features, "features"), args.features, 2, args.index, "joints")
    joints = features_to_joints(feats, skeleton=args.skeleton)
    save_npy(args.out, joints)
    print(f"wrote {args.out}: joints {tuple(joints.shape)} {joints.dtype} from features {tuple(feats.shape)}")
    return 0


# --------------------------------------------------------------------------- the model
def _set_threads(threads: int | None) -> None:
    """Torch threads for this process (on a busy machine 1 is often fastest; see the README)."""
    if threads is not None:
        if threads < 1:
            raise T2MLabError(f"--threads must be at least 1, got {threads}.")
        import torch

        torch.set_num_threads(threads)


def _cmd_train(args) -> int:
    from t2mlab.io import check_output_folder
    from t2mlab.train.runner import cli_train

    args.out = check_output_folder(args.out, "--out")
    _set_threads(args.threads)
    return cli_train(args.data, args.out, args.preset, args.stage, args.set,
                     progress="log" if args.no_progress else True)


def _cmd_generate(args) -> int:
    from t2mlab.generate import cli_generate

    return cli_generate(args.run, args.text, n=args.n, length=args.length, out=args.out, seed=args.seed,
                        renderer=args.renderer, device=args.device)


def _cmd_evaluate(args) -> int:
    from t2mlab.eval.protocol import cli_evaluate, journal_path, kept_journal_path
    from t2mlab.io import check_output_file

    args.out = check_output_file(args.out, "--out", (".json",))  # before the long run, not after
    for side in (journal_path(args.out), kept_journal_path(args.out)):
        if side.is_dir():
            raise T2MLabError(f"{side} is a folder, but evaluate keeps its finished replications in a file of that "
                              "name beside --out; move the folder away or pick another --out.")
    return cli_evaluate(args.run, args.data, replications=args.replications, out=args.out,
                        length_protocol=args.length_protocol, seed=args.seed, evaluator=args.evaluator,
                        workers=args.workers, progress=not args.no_progress, device=args.device,
                        **{k: v for k in ("batch_size", "mm_num_samples", "mm_num_repeats", "diversity_times",
                                          "mm_times") if (v := getattr(args, k)) is not None})


def _cmd_ablate(args) -> int:
    from t2mlab.ablation.runner import cli_ablate_args

    return cli_ablate_args(args)


def _cmd_bench(args) -> int:
    from t2mlab.bench import cli_bench

    return cli_bench(args.out, quick=args.quick, compare=args.compare, threads=args.threads)


def _cmd_demo(args) -> int:
    from t2mlab.ablation.runner import cli_ablate

    spec = Path(__file__).resolve().parents[1] / "ablations" / "quick.toml"
    if not spec.is_file():
        raise T2MLabError(f"the demo spec {spec} is missing; run `make demo` from a t2mlab checkout.")
    print(f"t2mlab demo: the quick ablation grid ({spec.name}) on the embedded corpus -- "
          "trains every Table 4 variant, evaluates them, writes tables and plots")
    return cli_ablate(spec, None, "local", progress=not args.no_progress)


def _cmd_cache(args) -> int:
    from t2mlab.cache import cli_cache

    return cli_cache(args.action, everything=args.all, older_than_min=args.older_than, dry_run=args.dry_run)


# --------------------------------------------------------------------------- pictures
def _cmd_render(args) -> int:
    from t2mlab.viz.render3d import cli_render

    return cli_render(args.motion, args.out, caption=args.caption, renderer=args.renderer, fps=args.fps, frame=args.frame,
                      index=args.index)


# --------------------------------------------------------------------------- the parser
class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line, like t2mlab's own (``-n 2.5``, a missing
    ``--out``): the problem and where the options are listed, not the usage block."""

    def error(self, message: str):
        self.exit(2, f"error: {self.prog}: {message}; see `{self.prog} --help`\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="python -m t2mlab",
        description="t2mlab: a teaching and ablation workbench for T2M (Guo et al., CVPR 2022).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    data = sub.add_parser("data", help="create or validate a dataset folder in the HumanML3D layout")
    data_sub = data.add_subparsers(dest="data_command", metavar="DATA_COMMAND")
    data_sub.required = True
    synth = data_sub.add_parser("synth", help="generate the embedded procedural corpus")
    synth.add_argument("--out", required=True, type=str, help="output folder (HumanML3D layout)")
    synth.add_argument("--motions", type=int, default=None, help="number of base motions (mirrors are added)")
    synth.add_argument("--seed", type=int, default=0, help="random seed; the same seed gives byte-identical files")
    synth.add_argument("--force", action="store_true", help="overwrite a corpus already in --out")
    synth.add_argument("--workers", type=int, default=1, help="worker processes (the bytes do not depend on it)")
    synth.set_defaults(handler=_cmd_data_synth)
    check = data_sub.add_parser("check", help="validate a dataset folder and print its statistics")
    check.add_argument("dir", type=Path, help="dataset folder (new_joint_vecs/, texts/, Mean.npy, Std.npy, split files)")
    check.add_argument("--dataset", choices=("auto", "t2m", "kit"), default="auto",
                       help="the layout's kind (auto: from the feature size)")
    check.add_argument("--json", default=None, help="also write the report (problems, warnings, statistics) as JSON")
    check.set_defaults(handler=_cmd_data_check)

    feats = sub.add_parser("features", help="joint positions (T, J, 3) -> HumanML3D features (T-1, D)")
    feats.add_argument("joints", type=Path, help=".npy file of joint positions (T, J, 3), metres, Y up")
    feats.add_argument("--out", required=True, help="output .npy of features")
    feats.add_argument("--skeleton", default="t2m", choices=["t2m", "kit"])
    feats.add_argument("--dtype", default="float32", choices=["float32", "float64"],
                       help="computation and output precision (the shipped HumanML3D files are float32)")
    feats.add_argument("--index", type=int, default=None,
                       help="for a batch (n, T, J, 3) as generate writes: convert motion K, cropped to its length")
    feats.add_argument("--tgt-offsets", type=Path, default=None,
                       help="(J, 3) target-skeleton offsets .npy; required for kit (see README)")
    feats.set_defaults(handler=_cmd_features)

    joints = sub.add_parser("joints", help="HumanML3D features (T, D) -> joint positions (T, J, 3)")
    joints.add_argument("features", type=Path, help=".npy file of features (T, 263) or (T, 251)")
    joints.add_argument("--out", required=True, help="output .npy of joint positions")
    joints.add_argument("--skeleton", default="t2m", choices=["t2m", "kit"])
    joints.add_argument("--index", type=int, default=None,
                        help="for a batch (n, T, D) as generate writes: convert motion K, cropped to its length")
    joints.set_defaults(handler=_cmd_joints)

    train = sub.add_parser("train", help="train all stages (or one) of a T2M run")
    train.add_argument("--data", required=True, type=Path, help="dataset folder in the HumanML3D layout")
    train.add_argument("--out", required=True, help="run folder (created; an interrupted run resumes)")
    train.add_argument("--preset", default="lab", choices=["smoke", "lab", "paper"])
    train.add_argument("--stage", default=None, choices=["autoencoder", "length", "vae", "all"],
                       help="train only this stage (default: all)")
    train.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="dotted config override, e.g. --set vae.attention=false (repeatable)")
    train.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's; 1 on a busy machine; another count changes the rounding, "
                       "so the numbers, and stages already trained are reused whatever it is)")
    train.add_argument("--no-progress", action="store_true",
                       help="log lines on stderr (every 30 s, at each curriculum length and stage end) instead of "
                       "progress bars")
    train.set_defaults(handler=_cmd_train)

    gen = sub.add_parser("generate", help="generate motions from free text with a trained run")
    gen.add_argument("run", type=Path, help="a run folder made by `train`")
    gen.add_argument("text", help='the caption, e.g. "a person walks forward and waves"')
    gen.add_argument("-n", type=int, default=3, help="how many motions (default 3)")
    gen.add_argument("--length", default=None, help="frames (40-196, KIT-ML 24-196; rounded down to a multiple of 4); default: sampled by text2length")
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--out", required=True, help="OUT.npy, or OUT.png/.gif/.mp4 (arrays saved beside it)")
    gen.add_argument("--renderer", default="raster", choices=["pyvista", "raster"],
                     help="for a picture: raster (default: scikit-image, no OpenGL, starts at once) or pyvista "
                     "(shaded 3D through off-screen OpenGL, a few seconds to start)")
    gen.add_argument("--device", default="cpu",
                     help="cpu (default: the same numbers on every machine with the same CPU vendor and --seed), cuda, "
                     "cuda:N or auto")
    gen.set_defaults(handler=_cmd_generate)

    ev = sub.add_parser("evaluate", help="the paper's evaluation protocol with replications and 95%% intervals")
    ev.add_argument("run", type=Path, help="a run folder made by `train`")
    ev.add_argument("--data", required=True, type=Path, help="dataset folder (its test split is used)")
    ev.add_argument("--replications", type=int, default=20)
    ev.add_argument("--out", required=True, help="RESULTS.json")
    ev.add_argument("--length-protocol", default=None, choices=["estimated", "real"],
                    help="text2length samples (the paper's 'Ours') or ground-truth lengths; default: the run's config")
    ev.add_argument("--evaluator", default=None, help="an evaluator cache folder or the official text_mot_match finest.tar")
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--batch-size", type=int, default=None, help="R-precision pool size (default: the official 32)")
    ev.add_argument("--mm-num-samples", type=int, default=None, help="MultiModality texts (default: the official 100)")
    ev.add_argument("--mm-num-repeats", type=int, default=None,
                    help="MultiModality motions generated per text (default: the official 30)")
    ev.add_argument("--diversity-times", type=int, default=None, help="Diversity pairs (default: the official 300)")
    ev.add_argument("--mm-times", type=int, default=None,
                    help="MultiModality pairs per text (default: the official 10)")
    ev.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                    help="worker processes for the replications (results do not depend on it)")
    ev.add_argument("--device", default=None,
                    help="where the run is loaded: cpu, cuda, cuda:N or auto (default: the run's train.device)")
    ev.add_argument("--no-progress", action="store_true")
    ev.set_defaults(handler=_cmd_evaluate)

    ablate = sub.add_parser("ablate", help="run (or resume) an ablation grid and write Table 4")
    from t2mlab.ablation.runner import add_cli_arguments

    add_cli_arguments(ablate)
    ablate.set_defaults(handler=_cmd_ablate)

    bench = sub.add_parser("bench", help="measure the speed of every stage against same-run baselines")
    bench.add_argument("--quick", action="store_true", help="fewer sizes and repeats (1-3 minutes on a 2-core machine)")
    bench.add_argument("--out", required=True, help="BENCH.json")
    bench.add_argument("--compare", type=Path, default=None, help="an earlier BENCH.json: print ratios against it")
    bench.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    bench.set_defaults(handler=_cmd_bench)

    demo = sub.add_parser("demo", help="the main job on the embedded data (`make demo`): the quick ablation grid")
    demo.add_argument("--no-progress", action="store_true")
    demo.set_defaults(handler=_cmd_demo)

    cache = sub.add_parser("cache", help="what t2mlab keeps in its cache ($T2MLAB_CACHE), and `cache clean`",
                           description="Without an action: the cache's entries by kind, with sizes and how many are "
                           "unfinished. `clean` deletes the unfinished ones (killed or abandoned work); with --all, "
                           "every entry t2mlab made. Everything in it is recomputed when needed; files t2mlab did not "
                           "make are never deleted.")
    cache.add_argument("action", nargs="?", choices=["clean"], default=None)
    cache.add_argument("--all", action="store_true", help="clean: delete every entry, finished ones too (refused "
                       "while a job seems to be running: it reads finished entries too)")
    cache.add_argument("--older-than", type=float, default=60.0, metavar="MINUTES",
                       help="clean: keep unfinished entries changed in the last MINUTES, which a running job may be "
                       "writing (default 60; 0 deletes them too)")
    cache.add_argument("--dry-run", action="store_true", help="clean: list what would be deleted, delete nothing")
    cache.set_defaults(handler=_cmd_cache)

    render = sub.add_parser("render", help="render a motion to PNG/GIF/MP4 (or export BVH)")
    render.add_argument("motion", type=Path, help=".npy of joints (T, 22, 3) or de-normalised features (T, 263), "
                        "or a batch of them as generate writes (side by side, cropped to OUT_lengths.npy)")
    render.add_argument("--out", required=True, help="OUT.png, OUT.gif, OUT.mp4 or OUT.bvh")
    render.add_argument("--caption", default=None, help="title drawn above the motion (not for .bvh)")
    render.add_argument("--renderer", default="pyvista", choices=["pyvista", "raster"],
                        help="pyvista (default: shaded 3D through off-screen OpenGL) or raster (scikit-image, no "
                        "OpenGL)")
    render.add_argument("--fps", type=float, default=None, help="output frame rate, 0.1-500 (a .gif: at most 100; default: the data's rate, 20 fps, KIT-ML 12.5)")
    render.add_argument("--frame", type=int, default=None, help="only for .png: which frame to draw (default: the middle one)")
    render.add_argument("--index", type=int, default=None, help="for a batch: render only motion K (required for .bvh)")
    render.set_defaults(handler=_cmd_render)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():  # restores the caller's showwarning on the way out
            warnings.showwarning = one_line_warning
            return int(args.handler(args) or 0)
    except T2MLabError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; finished work is kept and a rerun resumes it", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
