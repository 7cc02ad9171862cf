"""The ablation runner: train what each variant needs once, evaluate every cell, resume after any kill.

A grid (``ablation.spec``) becomes a small graph of tasks, each with a done-marker written
last and atomically, so a rerun after ``kill -9`` at any moment redoes only what is unfinished:

- ``evaluator``: the dataset's evaluator, trained once for all variants
  (``t2mlab.eval.evaluator.train_evaluator``; cached by data fingerprint and its config part
  under ``$T2MLAB_CACHE/evaluators``; done when its ``evaluator.json`` exists);
- ``<stage>-<hash>`` for stage in autoencoder, length, vae: one training stage, keyed by the
  hash of exactly the config fields it depends on (``t2mlab.train.runner.stage_hashes``:
  data fingerprint, the stage's sections, budgets and seed; the VAE's also covers the
  autoencoder it fine-tunes). Variants that leave a stage's fields alone get the same hash
  and share one training: every variant but "w/o SnC" shares the autoencoder, "w/ real
  length" shares the full model's VAE. Stages live in ``WORK/stages/<stage>-<hash>/`` (a run
  folder holding that stage, its prerequisites linked in) and resume from their checkpoints;
  done when their ``DONE`` marker carries the hash;
- ``cell`` (variant, training seed): a run folder ``WORK/cells/<cell>-<config hash>-<data fingerprint>/`` that
  links the stages it needs, evaluated with the spec's replications
  (``t2mlab.eval.protocol.evaluate``); done when ``RESULTS/cells/<cell>.json`` exists with the
  same key (config hash, protocol settings, evaluator, data).

Only what an unfinished cell needs runs: once a cell's file is written, its stages and the
evaluator are not needed for it any more, so committed results on a fresh machine (an empty
``WORK`` and cache) plus one more training seed train that seed's stages and nothing else.

Tasks run in this process (one worker), in local worker processes (``--workers K``, each
with ``cpu_count // K`` torch threads, stopping if the runner dies), or as submitit jobs
(``--executor slurm``; ``submitit-local`` runs the same path with submitit's local executor).
When every cell is done the report (``ablation.report``) is written from the cell files.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import multiprocessing
import os
import shutil
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from t2mlab.ablation.spec import AblationSpec, cell_name, cell_stages, load_spec
from t2mlab.config import config_hash, from_json, to_dict, to_json
from t2mlab.errors import T2MLabError
from t2mlab.io import atomic_path, read_json, write_json

EXECUTORS = ("local", "slurm", "submitit-local")
KEPT_JOURNAL = "evaluation-journal.json"  # in a cell's run folder: its last evaluation's replications
ASSET_FILES = ("meta/mean.npy", "meta/std.npy", "tagger.json", "vectors.npy", "vectors.json", "assets.json")


# ----------------------------------------------------------------------------- the plan
@dataclass
class Task:
    """One unit of work: a picklable payload for ``run_task`` and the keys it waits for."""

    key: str
    kind: str  # "evaluator" | "autoencoder" | "length" | "vae" | "cell"
    payload: dict
    deps: list[str] = field(default_factory=list)
    done: bool = False
    needed: bool = True  # an unfinished cell depends on it (see ``_mark_needed``)


@dataclass
class Plan:
    """Every task of a grid (done or not) and where things go."""

    spec: AblationSpec
    data: Path
    fingerprint: str
    work: Path
    out: Path
    tasks: dict[str, Task]
    cells: dict[tuple[str, int], dict]  # (variant, seed) -> {"task", "file", "run_dir", "config_hash", "key"}
    # stored cells computed on this embedded corpus as another CPU generated it: {cell name: its fingerprint}
    foreign: dict[str, str] = field(default_factory=dict)
    # stored cells whose key no longer matches, so they are computed again: {cell name: what changed}
    recomputed: dict[str, str] = field(default_factory=dict)

    def pending(self) -> list[Task]:
        """The tasks still to run: not done and needed by an unfinished cell."""
        return [t for t in self.tasks.values() if not t.done and t.needed]

    def not_needed(self) -> list[Task]:
        """Unfinished tasks that no unfinished cell depends on (their cells' results are stored)."""
        return [t for t in self.tasks.values() if not t.done and not t.needed]


def resolve_data(spec: AblationSpec, *, progress: bool = False) -> Path:
    """The spec's dataset folder: the (cached) embedded corpus, or its ``[data] path``; a spec whose
    ``data.dataset`` is not its data's (``spec.dataset_mismatch``, which ``load_spec`` checks too, but
    a spec made with ``dataclasses.replace`` skips that) is refused before any work."""
    from t2mlab.ablation.spec import dataset_mismatch

    if spec.data_path is not None and not Path(spec.data_path).is_dir():
        raise T2MLabError(f"the spec's [data] path {spec.data_path} is not a folder; point it at a HumanML3D-layout "
                          "folder.")
    if (mismatch := dataset_mismatch(spec)) is not None:
        raise T2MLabError(mismatch)
    if spec.data_path is not None:
        return Path(spec.data_path)
    from t2mlab.paths import embedded_corpus

    return embedded_corpus(spec.data_motions, spec.data_seed, progress=progress)


def default_work() -> Path:
    """Where trained stages and cell run folders go by default: ``$T2MLAB_CACHE/ablation``."""
    from t2mlab.paths import cache_dir

    return cache_dir() / "ablation"


def _key(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]


def cell_key(cfg_hash: str, spec: AblationSpec, evaluator_key: str, fingerprint: str) -> str:
    """What a cell's numbers depend on: its config, the protocol settings, the evaluator, the data."""
    return _key({"config": cfg_hash, "eval": spec.eval_options(), "evaluator": evaluator_key, "data": fingerprint})


def _foreign_fingerprint(stored: dict, ckey_for, data: Path, fp: str) -> str | None:
    """The data fingerprint of a stored cell computed on THIS embedded corpus as generated on
    another CPU, or None.

    The procedural corpus's floating-point rounding depends on the CPU: the same generator, size
    and seed gave another fingerprint on the project's AMD EPYC than on its Intel Xeon (with the
    same 900 test clips of the same lengths), and every cell key changes with it. Such a cell
    matches when its key is the one this spec gives with the stored fingerprint in place of
    this machine's, and its corpus folder names the same size, seed and generator. Real datasets are files, not generated: for them a fingerprint change
    means other data, and nothing is reused.
    """
    from t2mlab.paths import is_embedded_corpus_name

    prov = stored.get("provenance") or {}
    old = prov.get("data_fingerprint")
    name = Path(str(prov.get("data", ""))).name
    if not old or old == fp or not is_embedded_corpus_name(name) or name != Path(data).name:
        return None
    return old if stored.get("key") == ckey_for(old) else None


def make_plan(spec: AblationSpec, *, out=None, work=None, data: Path | None = None, progress: bool = False) -> Plan:
    """Build the task graph of ``spec`` and mark what is already done on disk.

    Stored cells computed on the same embedded corpus as generated on another CPU
    (``_foreign_fingerprint``) count as done when nothing else is left to compute: the report
    can be rewritten from them here. New cells beside them would be evaluated with this
    machine's corpus and evaluator, so a grid that mixes the two is refused with the fix.
    """
    from t2mlab.eval.evaluator import INFO_FILE, default_cache_root, evaluator_config_part, evaluator_key
    from t2mlab.provenance import data_fingerprint
    from t2mlab.train.loop import done_hash
    from t2mlab.train.runner import stage_hashes

    data = Path(data) if data is not None else resolve_data(spec, progress=progress)
    fp = data_fingerprint(data)
    out = Path(out) if out is not None else spec.out
    stored_cells = {f.stem: _read_cell(f) for f in sorted((out / "cells").glob("*.json"))}  # each read once
    if (foreign_spec := other_spec_message(stored_cells, out, spec.name)) is not None:
        raise T2MLabError(foreign_spec)
    work = Path(work) if work is not None else (spec.work or default_work())
    base = spec.base_config()
    ev_root = default_cache_root()
    ev_key = evaluator_key(fp, evaluator_config_part(base))
    common = {"data": str(data), "fingerprint": fp, "work": str(work)}
    tasks: dict[str, Task] = {}
    tasks["evaluator"] = Task("evaluator", "evaluator", {**common, "kind": "evaluator", "cfg": to_json(base),
                                                         "cache_root": str(ev_root)},
                              done=(ev_root / f"evaluator-{ev_key}" / INFO_FILE).is_file())
    cells, foreign, recomputed = {}, {}, {}
    stored_evaluators: dict[str, list[str]] = {}  # {evaluator checksum: stored cells it scored} (this CPU's)
    ev_part = evaluator_config_part(base)
    for variant, seed in spec.cells():
        cfg = spec.cell_config(variant, seed)
        hashes = stage_hashes(cfg, fp)
        needed = cell_stages(cfg)
        stage_dirs = {}
        for stage in needed:
            key = f"{stage}-{hashes[stage]}"
            folder = work / "stages" / key
            stage_dirs[stage] = str(folder)
            if key not in tasks:
                deps = [f"autoencoder-{hashes['autoencoder']}"] if stage == "vae" and cfg.vae.snippets else []
                links = {"autoencoder": str(work / "stages" / deps[0])} if deps else {}
                tasks[key] = Task(key, stage, {**common, "kind": stage, "cfg": to_json(cfg), "dir": str(folder),
                                               "hash": hashes[stage], "links": links},
                                  deps=deps, done=done_hash(folder, stage) == hashes[stage])
        name = cell_name(variant, seed)
        chash = config_hash(cfg)
        file = out / "cells" / f"{name}.json"
        ckey = cell_key(chash, spec, ev_key, fp)
        run_dir = work / "cells" / f"{name}-{chash}-{fp[:8]}"  # one per data too: grids on two corpora never share one
        stored = stored_cells.get(name)
        done = stored is not None and stored.get("key") == ckey
        if done and (checksum := stored.get("provenance", {}).get("evaluator_checksum")):
            stored_evaluators.setdefault(checksum, []).append(name)  # which evaluator scored the stored cells
        if stored is not None and not done:
            old = _foreign_fingerprint(stored, lambda f: cell_key(chash, spec, evaluator_key(f, ev_part), f), data, fp)
            if old is not None:
                foreign[name], done = old, True
            else:
                recomputed[name] = _what_changed(stored, chash, spec, ev_key, fp)
        task = Task(f"cell:{name}", "cell",
                    {**common, "kind": "cell", "cfg": to_json(cfg), "base_cfg": to_json(base),
                     "cache_root": str(ev_root), "variant": variant, "seed": seed, "label": spec.variant(variant).label,
                     "dir": str(run_dir), "stages": stage_dirs, "stage_hashes": hashes, "file": str(file), "key": ckey,
                     "eval": spec.eval_options(), "evaluator_key": ev_key, "spec": spec.name,
                     "length_captions": spec.plots["length_captions"]},
                    deps=["evaluator"] + [f"{s}-{hashes[s]}" for s in needed], done=done)
        tasks[task.key] = task
        cells[(variant, seed)] = {"task": task.key, "file": file, "run_dir": run_dir, "config_hash": chash,
                                  "key": ckey, "cfg": cfg}
    _mark_needed(tasks)
    todo = sorted(k.removeprefix("cell:") for k, t in tasks.items() if t.kind == "cell" and not t.done)
    if todo and stored_evaluators:
        for t in tasks.values():  # a new cell checks the evaluator it gets against the stored cells'
            if t.kind == "cell" and not t.done:
                t.payload["stored_evaluators"] = stored_evaluators
        if tasks["evaluator"].done:  # refused now, before hours of training, when the cached one differs
            cached = read_json(ev_root / f"evaluator-{ev_key}" / INFO_FILE, "evaluator record").get("checksum")
            mixed = evaluator_mix_message(stored_evaluators, cached, out, todo)
            if mixed:
                raise T2MLabError(mixed)
    if foreign and todo:
        olds = ", ".join(sorted({f[:12] for f in foreign.values()}))
        raise T2MLabError(
            f"{len(foreign)} stored cells in {out / 'cells'} were computed on the embedded corpus {data.name} as "
            f"another CPU generated it (data fingerprint {olds}; here {fp[:12]}: the same motions and captions, "
            f"rounded differently), with that machine's evaluator, but {len(todo)} cells ({', '.join(todo[:4])}"
            f"{', ...' if len(todo) > 4 else ''}) would be computed here with this machine's corpus and evaluator, "
            "and one table must not mix the two; compute the whole grid here with --out ANOTHER_FOLDER, or leave "
            "the new seeds or variants out of the spec to rewrite the report from the stored cells.")
    return Plan(spec, data, fp, work, out, tasks, cells, foreign, recomputed)


def _mark_needed(tasks: dict[str, Task]) -> None:
    """``needed`` = an unfinished cell depends on the task, directly or through another task.

    A stage whose cells are all stored (e.g. the committed results, with the work folder or
    cache cleared) would otherwise be retrained for nothing.
    """
    needed: set[str] = set()
    stack = [k for k, t in tasks.items() if t.kind == "cell" and not t.done]
    while stack:
        key = stack.pop()
        if key not in needed:
            needed.add(key)
            stack.extend(tasks[key].deps)
    for key, task in tasks.items():
        task.needed = key in needed


def evaluator_mix_message(stored: dict[str, list[str]], checksum: str | None, out: Path, todo) -> str | None:
    """Why new cells scored with evaluator ``checksum`` must not join cells ``stored`` (None: they may).

    An evaluator's cache key names its config and data, not the torch thread count or the CPU it
    was trained with, which change its weights: on an empty cache (another machine, ``cache clean``,
    other ``--threads`` or ``--workers``) the same key can hold another evaluator, and one table must
    compare every variant through one evaluator.
    """
    others = {c: names for c, names in stored.items() if c != checksum}
    if not others:
        return None
    olds = "; ".join(f"{c[:12]} ({len(n)} cells, e.g. {n[0]})" for c, n in sorted(others.items()))
    return (f"stored cells in {Path(out) / 'cells'} were scored with evaluator {olds}, but the evaluator here "
            f"(same config and data) is {str(checksum)[:12]}, trained with another torch thread count, CPU or code, "
            f"so {len(todo)} new cells ({', '.join(list(todo)[:3])}{', ...' if len(todo) > 3 else ''}) would not be "
            "comparable with them; compute the whole grid with this evaluator in --out ANOTHER_FOLDER, or put back "
            "the evaluator those cells used (its $T2MLAB_CACHE/evaluators/evaluator-<key> folder) and rerun")


def _what_changed(stored: dict, cfg_hash: str, spec: AblationSpec, evaluator_key: str, fingerprint: str) -> str:
    """Why a stored cell's key differs from the one the spec gives now, in words (``cell_key``'s parts)."""
    prov = stored.get("provenance") or {}
    why = []
    if stored.get("config_hash") != cfg_hash:
        why.append("its config")
    protocol = prov.get("protocol") or {}
    settings = [f"{k} {protocol[k]} -> {v}" for k, v in spec.eval_options().items()
                if k in protocol and protocol[k] != v]
    if settings:
        why.append("the protocol (" + ", ".join(settings) + ")")
    if prov.get("evaluator_key") not in (None, evaluator_key):
        why.append("the evaluator")
    if prov.get("data_fingerprint") not in (None, fingerprint):
        why.append("the data")
    return ", ".join(why) or "the protocol seed or another setting"


def other_spec_message(stored_cells: dict[str, dict | None], out: Path, name: str) -> str | None:
    """Why results folder ``out`` is not spec ``name``'s (its stored cells, ``{cell name: cell file's
    JSON}``, name another spec), or None.

    A cell file counts as done by its key alone, so another grid writing into the folder would
    replace some of its cells, keep the rest beside its own, and rewrite its report."""
    owners: dict[str, int] = {}
    for stored in stored_cells.values():
        owner = stored.get("spec") if isinstance(stored, dict) else None
        if isinstance(owner, str) and owner != name:
            owners[owner] = owners.get(owner, 0) + 1
    if not owners:
        return None
    which = ", ".join(f"{o!r} ({n} cells)" for o, n in sorted(owners.items()))
    return (f"{out} holds the results of another spec ({which} in {Path(out) / 'cells'}), and spec {name!r} would "
            f"overwrite and mix with them; give spec {name!r} its own results folder (--out DIR, or out = \"...\" in "
            f"the spec), or, if it is that grid renamed, give it back its name ({sorted(owners)[0]!r}).")


def _read_cell(path: Path) -> dict | None:
    """A stored cell's JSON, or None when there is none."""
    if not path.is_file():
        return None
    try:
        return read_json(path, "cell result")
    except T2MLabError:
        return None  # unreadable: recompute (never happens with atomic writes, but cheap to survive)


# ----------------------------------------------------------------------------- task bodies
def _link(target: Path, link: Path) -> None:
    """``link`` -> ``target`` (a relative symlink; a copy where symlinks are not allowed)."""
    if link.is_symlink() or link.exists():
        if link.is_symlink() and link.resolve() == target.resolve():
            return
        if link.is_symlink() or link.is_file():
            link.unlink()
        else:
            shutil.rmtree(link)
    link.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.symlink(os.path.relpath(target, link.parent), link, target_is_directory=True)
    except OSError:
        shutil.copytree(target, link)


def _copy_assets(src: Path, dst: Path) -> None:
    """Copy the shared run assets (statistics, tagger, vectors) so ``prepare_run`` reuses them."""
    for rel in ASSET_FILES:
        s, d = src / rel, dst / rel
        if s.is_file() and not d.is_file():
            with atomic_path(d) as tmp:  # assets.json, the marker, is copied last
                shutil.copyfile(s, tmp)


def _claim_run_folder(folder: Path, cfg_json: str) -> None:
    """Make ``folder`` a run folder (config.json first) before links and assets go into it.

    ``prepare_run`` refuses a non-empty folder without config.json (it might be a user's);
    it rewrites this file with the data path filled in.
    """
    from t2mlab.io import write_text

    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "config.json").is_file():
        write_text(folder / "config.json", cfg_json)


def _train_stage(p: dict, progress: bool) -> dict:
    from t2mlab.train.autoencoder import train_autoencoder
    from t2mlab.train.length import train_length_estimator
    from t2mlab.train.loop import done_hash
    from t2mlab.train.runner import prepare_run
    from t2mlab.train.vae import train_vae

    folder, stage = Path(p["dir"]), p["kind"]
    if done_hash(folder, stage) == p["hash"]:
        return {"reused": True}
    cfg = from_json(p["cfg"])
    _claim_run_folder(folder, p["cfg"])
    for name, src in p["links"].items():
        _link(Path(src) / name, folder / name)
    ctx = prepare_run(cfg, p["data"], folder, data_fingerprint=p["fingerprint"])
    fn = {"autoencoder": train_autoencoder, "length": train_length_estimator, "vae": train_vae}[stage]
    summary = fn(cfg, ctx.folder, folder, progress=progress, ctx=ctx)
    return {k: summary.get(k) for k in ("steps", "seconds", "final") if k in summary}


def _train_evaluator(p: dict, progress: bool) -> dict:
    from t2mlab.eval.evaluator import train_evaluator

    handle = train_evaluator(from_json(p["cfg"]), p["data"], p["cache_root"], progress=progress)
    return {"checksum": handle.checksum, "path": str(handle.path)}


def _run_cell(p: dict, progress: bool) -> dict:
    from t2mlab.ablation.report import text2length_entries
    from t2mlab.eval.evaluator import train_evaluator
    from t2mlab.eval.journal import keep_journal
    from t2mlab.eval.protocol import evaluate, journal_path
    from t2mlab.provenance import code_revision
    from t2mlab.train.runner import prepare_run

    cfg = from_json(p["cfg"])
    run_dir = Path(p["dir"])
    _claim_run_folder(run_dir, p["cfg"])
    for stage, src in p["stages"].items():
        _link(Path(src) / stage, run_dir / stage)
    _copy_assets(Path(p["stages"]["vae"]), run_dir)  # same assets hash as every stage of this cell
    prepare_run(cfg, p["data"], run_dir, data_fingerprint=p["fingerprint"])
    ev = train_evaluator(from_json(p["base_cfg"]), p["data"], p["cache_root"], progress=False)  # cached: loads
    mixed = evaluator_mix_message(p.get("stored_evaluators") or {}, ev.checksum, Path(p["file"]).parents[1],
                                  [cell_name(p["variant"], p["seed"])])
    if mixed:  # the evaluator was trained in this run (the plan could not compare it beforehand)
        raise T2MLabError(mixed)
    t0 = time.perf_counter()
    journal = journal_path(p["file"])  # a killed cell resumes its evaluation at the first missing replication
    kept = run_dir / KEPT_JOURNAL  # the last finished evaluation's: more replications reuse its ones
    res = evaluate({p["variant"]: run_dir}, p["data"], ev, progress=progress, journal=journal, reuse=[kept],
                   **p["eval"])
    stage_done = {s: read_json(Path(src) / s / "DONE", "stage marker") for s, src in p["stages"].items()}
    result = {
        "format": "t2mlab-ablation-cell-1",
        "key": p["key"],
        "spec": p["spec"],
        "variant": p["variant"],
        "label": p["label"],
        "seed": p["seed"],
        "config_hash": config_hash(cfg),
        "config": to_dict(cfg),
        "records": res.records,
        "summary": res.summary,
        "replications": res.replications,
        "provenance": {**res.provenance, "code_revision": code_revision(), "stage_hashes": p["stage_hashes"],
                       "stages": {s: {"dir": src, "summary": {k: v for k, v in d.items() if k != "lengths"}}
                                  for (s, src), d in zip(p["stages"].items(), stage_done.values())},
                       "evaluator_key": p["evaluator_key"], "run_dir": str(run_dir), "eval_seconds": time.perf_counter() - t0},
    }
    n_captions = p["length_captions"]
    if cfg.generate.length_estimator and n_captions > 0:  # the report's length plots, from results alone
        entries = text2length_entries(cfg, run_dir, p["data"], n_captions, cell_name(p["variant"], p["seed"]))
        result["text2length"] = {"n_captions": n_captions, "entries": entries}
    write_json(p["file"], result)  # atomic: the cell is done exactly when this file exists
    keep_journal(journal, kept)
    resumed = res.provenance.get("replications_resumed") or []
    note = (f"{len(resumed)} of {len(res.replications)} replications kept from an earlier evaluation of it"
            if resumed else "")
    return {"file": p["file"], "note": note}


def run_task(payload: dict, progress: bool = False, threads: int | None = None) -> dict:
    """Run one task (in whatever process or job it lands); returns a small summary with its time."""
    if threads:
        import torch

        torch.set_num_threads(int(threads))
    t0 = time.perf_counter()
    kind = payload["kind"]
    if kind == "evaluator":
        out = _train_evaluator(payload, progress)
    elif kind == "cell":
        out = _run_cell(payload, progress)
    else:
        out = _train_stage(payload, progress)
    out["seconds"] = time.perf_counter() - t0
    return out


# ----------------------------------------------------------------------------- executors
class _InlineExecutor:
    """Runs each task in this process when it is submitted (one worker; progress bars shown)."""

    capacity = 1

    def __init__(self, threads: int, progress: bool):
        self.threads, self.progress = threads, progress

    def submit(self, task: Task):
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(run_task(task.payload, self.progress, self.threads))
        except Exception as err:  # noqa: BLE001 - reported by the scheduler
            fut.set_exception(err)
        return fut

    def wait(self, handles):
        return

    def close(self, abort: bool = False):
        return


def _worker_init(threads: int, parent: int) -> None:
    """Pool worker set-up: torch threads, one-line warnings, and exit when the runner that
    started us is gone (kill -9)."""
    import warnings

    from t2mlab.errors import one_line_warning

    os.environ["OMP_NUM_THREADS"] = str(threads)
    warnings.showwarning = one_line_warning  # a worker's warnings read like the command line's
    import torch

    torch.set_num_threads(threads)

    def watch():
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True).start()


class _PoolExecutor:
    """Local worker processes (spawned, so each has a clean torch)."""

    def __init__(self, workers: int, threads: int):
        self.capacity = workers
        ctx = multiprocessing.get_context("spawn")
        self.pool = cf.ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init,
                                           initargs=(threads, os.getpid()))

    def submit(self, task: Task):
        return self.pool.submit(run_task, task.payload, False, None)

    def wait(self, handles):
        cf.wait(handles, return_when=cf.FIRST_COMPLETED)

    def close(self, abort: bool = False):
        if abort:  # Ctrl-C: stop our workers now (their stages resume from checkpoints on the rerun)
            for proc in list(getattr(self.pool, "_processes", {}).values()):
                proc.terminate()
        self.pool.shutdown(wait=not abort, cancel_futures=True)


class _SubmititJob:
    def __init__(self, job):
        self.job = job

    def done(self) -> bool:
        return self.job.done()

    def result(self):
        return self.job.result()


class _SubmititExecutor:
    """submitit jobs (SLURM, or its local executor): the same ``run_task`` in a job per task."""

    capacity = 10**6  # the cluster queues them

    def __init__(self, folder: Path, cluster: str, threads: int, params: dict, poll: float):
        import submitit

        if cluster == "slurm" and shutil.which("sbatch") is None:
            raise T2MLabError("--executor slurm needs SLURM's sbatch on this machine; run on the cluster's login "
                              "node, or use --executor local here.")
        self.executor = submitit.AutoExecutor(folder=str(folder / "%j"), cluster=cluster)
        base = {"timeout_min": 24 * 60, "cpus_per_task": max(1, threads)}
        base.update(params)  # the spec's [slurm] table wins
        self.executor.update_parameters(**base)
        # torch in a job uses the cores the job was given
        self.threads, self.poll = int(base["cpus_per_task"]), poll

    def submit(self, task: Task):
        self.executor.update_parameters(name=f"t2mlab-{task.key.replace(':', '-')}")
        return _SubmititJob(self.executor.submit(run_task, task.payload, False, self.threads))

    def wait(self, handles):
        while not any(h.done() for h in handles):
            time.sleep(self.poll)

    def close(self, abort: bool = False):
        return  # submitted jobs keep running; a rerun finds their results


def default_workers() -> int:
    """One worker on machines of 1-2 cores (tasks use the cores through torch threads), else two."""
    return 1 if (os.cpu_count() or 1) <= 2 else 2


# ----------------------------------------------------------------------------- scheduling
@dataclass
class RunOutcome:
    """What one ``run_ablation`` call did."""

    plan: Plan
    ran: list[str]
    reused: list[str]
    failed: dict[str, str]
    seconds: float
    report: dict | None = None


def _schedule(plan: Plan, executor, *, progress: bool, log, on_done=None) -> tuple[list[str], dict[str, str]]:
    """Run the plan's pending tasks, each once its dependencies are done; returns (ran, failed).

    ``on_done(key, info)`` runs after each finished task; an exception from it stops the run."""
    pending = {t.key: t for t in plan.pending()}
    done = {k for k, t in plan.tasks.items() if t.done}
    running: dict[str, object] = {}
    ran, failed = [], {}
    bar = None
    if progress and pending:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(pending), desc=f"ablate {plan.spec.name}", unit="task", position=0)
    started = {}
    try:
        while pending or running:
            blocked = [k for k, t in pending.items() if any(d in failed for d in t.deps)]
            for k in blocked:
                failed[k] = "skipped: " + ", ".join(d for d in pending[k].deps if d in failed) + " failed"
                pending.pop(k)
                if bar is not None:
                    bar.update(1)
            ready = [k for k, t in pending.items() if all(d in done for d in t.deps)]
            for k in ready:
                if len(running) >= executor.capacity:
                    break
                task = pending.pop(k)
                started[k] = time.perf_counter()
                log(f"start {k}")
                running[k] = executor.submit(task)
            if not running:
                if pending:  # nothing runnable and nothing running: a dependency is missing from the plan
                    raise T2MLabError(f"tasks {sorted(pending)} wait for tasks that never run; this is a bug in the plan.")
                break
            executor.wait(list(running.values()))
            for k in [k for k, h in running.items() if h.done()]:
                handle = running.pop(k)
                try:
                    info = handle.result()
                    done.add(k)
                    plan.tasks[k].done = True
                    ran.append(k)
                    note = f"; {info['note']}" if isinstance(info, dict) and info.get("note") else ""
                    log(f"done {k} ({info.get('seconds', time.perf_counter() - started[k]):.1f} s{note})")
                except Exception as err:  # noqa: BLE001 - one failed task must not stop independent ones
                    failed[k] = f"{type(err).__name__}: {err}"
                    log(f"FAILED {k}: {failed[k]}")
                else:
                    if on_done is not None:
                        on_done(k, info)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix_str(k[:40])
    finally:
        if bar is not None:
            bar.close()
    return ran, failed


def run_ablation(spec: AblationSpec | str | Path, *, workers: int | None = None, executor: str = "local",
                 out=None, work=None, threads: int | None = None, progress: bool = True, report: bool = True,
                 slurm: dict | None = None, poll: float = 5.0, quiet: bool = False) -> RunOutcome:
    """Run (or resume) a grid and write its report; see the module docstring.

    ``workers``: parallel local workers (default: the spec's ``workers``); ``threads``: torch
    threads per task (default ``cpu_count // workers``); ``executor``: "local", "slurm" or
    "submitit-local"; ``slurm``: extra ``submitit`` parameters (``slurm_partition``,
    ``timeout_min``, ``gpus_per_node`` ...); ``out``/``work`` override the spec's folders.
    """
    if not isinstance(spec, AblationSpec):
        spec = load_spec(spec)
    if executor not in EXECUTORS:
        raise T2MLabError(f"unknown executor {executor!r}; choose one of {', '.join(EXECUTORS)}.")
    workers = (spec.workers or default_workers()) if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise T2MLabError(f"--workers (the spec's workers) must be a positive integer, got {workers!r}.")
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
        raise T2MLabError(f"--threads must be at least 1, got {threads!r}.")  # as train and bench
    if threads is None:
        # local: share this machine's cores; a cluster job gets its own (the [slurm] cpus_per_task)
        threads = max(1, (os.cpu_count() or 1) // workers) if executor == "local" else 1
    from t2mlab.io import check_output_folder
    from t2mlab.paths import check_cache_dir

    # the folders before any work (make_plan may generate the corpus; tasks write into both)
    check_cache_dir()  # the corpus, the evaluators and (by default) the work folder live there
    out = check_output_folder(spec.out if out is None else out, "the results folder (--out or the spec's out)")
    work = check_output_folder((spec.work or default_work()) if work is None else work,
                               "the work folder (--work or the spec's work)")
    t0 = time.perf_counter()
    plan = make_plan(spec, out=out, work=work, progress=progress)
    plan.out.mkdir(parents=True, exist_ok=True)
    log_path = plan.out / "runner.log"

    def log(msg: str) -> None:
        line = f"{time.strftime('%Y-%m-%dT%H:%M:%S')} {msg}"
        with open(log_path, "a") as fh:  # append-only log; a torn last line after kill -9 is harmless
            fh.write(line + "\n")
        if quiet:
            return
        if not progress:
            print(line, file=sys.stderr)
        elif not msg.startswith("start "):  # between the progress bars: what finished, failed or changed
            from tqdm.auto import tqdm

            tqdm.write(line, file=sys.stderr)

    reused = [k for k, t in plan.tasks.items() if t.done]
    not_needed = len(plan.not_needed())
    skipped = f", {not_needed} not needed (their cells are stored)" if not_needed else ""
    log(f"spec {spec.name} ({spec.spec_hash()}): {len(plan.tasks)} tasks, {len(reused)} already done{skipped}, "
        f"executor {executor}, workers {workers}, threads {threads}")
    if plan.foreign:
        olds = ", ".join(sorted({f[:12] for f in plan.foreign.values()}))
        log(f"{len(plan.foreign)} stored cells were computed on {plan.data.name} as another CPU generated it "
            f"(data fingerprint {olds}, here {plan.fingerprint[:12]}: the same motions and captions, rounded "
            "differently); they are reused as they are")
    by_reason: dict[str, list[str]] = {}
    for name, why in plan.recomputed.items():
        by_reason.setdefault(why, []).append(name)
    for why, names in by_reason.items():
        log(f"{len(names)} stored cells ({', '.join(names[:4])}{', ...' if len(names) > 4 else ''}) are computed "
            f"again: {why} changed since they were stored")
    nothing_to_submit = executor != "local" and not plan.pending()
    if nothing_to_submit:  # every cell is stored: only the report is written, here (no sbatch needed)
        log(f"every task is done: nothing to submit to {executor}; the report is written on this machine")
    if (executor == "local" and workers == 1) or nothing_to_submit:
        ex = _InlineExecutor(threads, progress)
        import torch

        old_threads = torch.get_num_threads()
    elif executor == "local":
        ex, old_threads = _PoolExecutor(workers, threads), None
    else:
        ex, old_threads = _SubmititExecutor(plan.out / "submitit", "slurm" if executor == "slurm" else "local",
                                            threads, {**spec.slurm, **(slurm or {})}, poll), None
    stored = next((t.payload["stored_evaluators"] for t in plan.tasks.values() if t.payload.get("stored_evaluators")),
                  None)
    todo = [t.key.removeprefix("cell:") for t in plan.pending() if t.kind == "cell"]
    if todo:  # cells are about to change: an earlier report no longer vouches for the folder
        from t2mlab.ablation.report import retract_report

        retract_report(plan.out)

    def check_evaluator(key: str, info: dict) -> None:
        # an evaluator trained now is compared with the stored cells' at once, before any stage trains
        mixed = evaluator_mix_message(stored, info.get("checksum"), plan.out, todo) if key == "evaluator" else None
        if mixed:
            log(f"stopped: {mixed}")
            raise T2MLabError(mixed)

    try:
        ran, failed = _schedule(plan, ex, progress=progress, log=log, on_done=check_evaluator if stored else None)
    except BaseException:
        ex.close(abort=True)
        raise
    else:
        ex.close()
    finally:
        if old_threads is not None:
            import torch

            torch.set_num_threads(old_threads)
    outcome = RunOutcome(plan, ran, reused, failed, time.perf_counter() - t0)
    if failed:
        log(f"{len(failed)} tasks failed: {', '.join(sorted(failed))}")
        return outcome
    if report:
        from t2mlab.ablation.report import write_report

        outcome.report = write_report(plan, progress=progress)
        log(f"report written to {plan.out}")
    outcome.seconds = time.perf_counter() - t0
    return outcome


def cli_ablate(spec, workers: int | None = None, executor: str = "local", *, out=None, work=None,
               threads: int | None = None, progress: bool = True) -> int:
    """``python -m t2mlab ablate SPEC.toml [--workers K] [--executor local|slurm] [--out DIR] [--work DIR]``.

    Resumes by default: finished cells and stages are reused. Prints the table and where the
    results are; returns 0, or 1 when a task failed (the others are kept for the rerun).
    """
    outcome = run_ablation(spec, workers=workers, executor=executor, out=out, work=work, threads=threads,
                           progress=progress)
    p = outcome.plan
    ran_cells = sum(k.startswith("cell:") for k in outcome.ran)
    print(f"{p.spec.name}: {len(outcome.ran)} tasks run ({ran_cells} cells), {len(outcome.reused)} reused, "
          f"{outcome.seconds:.0f} s")
    if outcome.failed:
        for k, msg in sorted(outcome.failed.items()):
            print(f"failed {k}: {msg}", file=sys.stderr)
        print(f"{len(outcome.failed)} tasks failed; fix the cause and rerun the same command to resume.", file=sys.stderr)
        return 1
    if outcome.report:
        print(outcome.report["table_markdown"])
        if outcome.report.get("warning"):
            print(f"warning: {outcome.report['warning']}", file=sys.stderr)
        print(f"results in {p.out} (report.md, table.md/.csv/.tex, records.jsonl, bayes.json, *.png)")
    return 0


def add_cli_arguments(parser) -> None:
    """Add the ``ablate`` options to an argparse (sub)parser; ``cli_ablate_args`` runs them."""
    parser.add_argument("spec", help="the grid spec, e.g. ablations/quick.toml")
    parser.add_argument("--workers", type=int, default=None, help="parallel local workers (default: the spec's)")
    parser.add_argument("--executor", choices=EXECUTORS, default="local",
                        help="local worker processes, SLURM through submitit, or submitit's local executor")
    parser.add_argument("--out", default=None, help="results folder (default: the spec's out)")
    parser.add_argument("--work", default=None,
                        help="trained stages and run folders (default: $T2MLAB_CACHE/ablation)")
    parser.add_argument("--threads", type=int, default=None, help="torch threads per task (default: cores // workers; it changes the rounding, so "
                        "the numbers: stored cells, stages and the evaluator are reused whatever it is)")
    parser.add_argument("--no-progress", action="store_true", help="log lines instead of progress bars")


def cli_ablate_args(args) -> int:
    """``cli_ablate`` from the namespace of a parser set up by ``add_cli_arguments``."""
    return cli_ablate(args.spec, args.workers, args.executor, out=args.out, work=args.work, threads=args.threads,
                      progress=not args.no_progress)


__all__ = ["add_cli_arguments", "cli_ablate_args", "Task", "Plan", "RunOutcome", "make_plan", "run_ablation", "run_task", "cli_ablate", "resolve_data",
           "default_work", "default_workers", "cell_key", "evaluator_mix_message", "EXECUTORS"]
