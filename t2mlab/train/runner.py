"""The run folder and the three-stage pipeline: ``train_run`` and ``python -m t2mlab train``.

Run folder layout (everything needed to rebuild and use the run, nothing else)::

    RUN/config.json          the RunConfig (t2mlab.config.to_json); the run is rebuilt from it
    RUN/provenance.json      code revision, data fingerprint, config hash, stage hashes, machine
                             (of the latest opening; ``created`` keeps the first one's revision and time)
    RUN/meta/mean.npy        (D,) Mean.npy of the data
    RUN/meta/std.npy         (D,) training std (root/contact dims / 25, official meta std)
    RUN/tagger.json          caption tagger for free text: learned on the train captions (t2mlab.text.Tagger),
                             or spaCy's where the spacy extra is installed (text.tokenize.run_tagger)
    RUN/vectors.npy/.json    word vectors (WordVectors.save(RUN, "vectors"))
    RUN/assets.json          hash of the data + text settings the four files above came from
    RUN/<stage>/checkpoint.pt   models, optimisers, progress, RNG states (resume) -- stages:
    RUN/<stage>/losses.csv      autoencoder, length, vae
    RUN/<stage>/DONE            JSON: the stage hash and a summary (steps, time per step ...)

Each stage has a hash of the config fields it depends on (``stage_hashes``; the VAE's also
covers the autoencoder it fine-tunes). Rerunning with the same config reuses DONE stages and
resumes unfinished ones from their checkpoint (a DONE whose checkpoint.pt is gone is trained again);
a config that changes what a stage already present in the folder was trained with is refused
with the fix (a new ``--out``, the same flags, or deleting ``RUN/<stage>``). Changing only
stages not yet trained is allowed and ``config.json`` is updated.

The pipeline order is the official one (§1.1): snippet autoencoder, text2length, temporal
VAE (the VAE needs the autoencoder; the length estimator is independent).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from t2mlab.checkpoint import save_config, train_command
from t2mlab.config import RunConfig, config_hash, from_json, preset, to_dict
from t2mlab.data.humanml3d import HumanML3DFolder
from t2mlab.data.items import MotionItem, items_for
from t2mlab.errors import T2MLabError
from t2mlab.io import read_json, save_npy, write_json
from t2mlab.train.dataset import run_mean_std
from t2mlab.train.loop import STAGES, done_hash, load_stage

# config fields that never change a trained result (or belong to no training stage)
_NEUTRAL = {("preset",), ("data", "path"), ("train", "device"), ("train", "log_every")}


# ---------------------------------------------------------------------------- hashing
def _section(cfg: RunConfig, name: str, drop: tuple[str, ...] = ()) -> dict:
    d = dataclasses.asdict(getattr(cfg, name))
    for key in drop:
        d.pop(key, None)
    return d


def _h(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]


def stage_hashes(cfg: RunConfig, data_fingerprint: str) -> dict[str, str]:
    """Hash of what each stage (and the shared assets) depends on.

    - assets (meta stats, tagger, vectors): data fingerprint, data section, text vectors/sizes, seed;
    - autoencoder: data + autoencoder section + its step budget + seed;
    - length: assets + length section + text section (but ``text.pos_tags``) + its budget;
    - vae: assets + text + vae sections + VAE budgets (+ the autoencoder hash with snippets,
      + ``train.precision`` when it is not float32).
    """
    t = cfg.train
    data = _section(cfg, "data", ("path",))
    text_assets = {k: v for k, v in _section(cfg, "text").items() if k in ("vectors", "word_dim", "max_text_len")}
    assets = _h({"fp": data_fingerprint, "data": data, "text": text_assets, "seed": t.seed})
    ae = _h({"fp": data_fingerprint, "data": data, "ae": _section(cfg, "autoencoder"),
             "steps": t.autoencoder_max_steps, "seed": t.seed})
    # text2length always reads the POS tags (w/o PoS switches the generator's text encoder
    # only), so the switch is set to its default in the length hash: "w/o PoS" shares the
    # full model's length estimator, and default hashes stay what they were
    length = _h({"assets": assets, "length": _section(cfg, "length"),
                 "text": {**_section(cfg, "text"), "pos_tags": True}, "steps": t.length_max_steps})
    vae_parts = {"assets": assets, "text": _section(cfg, "text"), "vae": _section(cfg, "vae"),
                 "ae": ae if cfg.vae.snippets else None,
                 "steps": [t.vae_max_steps_per_stage, t.vae_max_steps]}
    if t.precision != "float32":  # only then, so float32 hashes are those of earlier versions
        vae_parts["precision"] = t.precision
    vae = _h(vae_parts)
    return {"assets": assets, "autoencoder": ae, "length": length, "vae": vae}


def _diff(old: RunConfig, new: RunConfig) -> list[str]:
    a, b = to_dict(old), to_dict(new)
    out = []
    for section in b:
        if isinstance(b[section], dict):
            for k in b[section]:
                if (section, k) in _NEUTRAL:
                    continue
                if a.get(section, {}).get(k) != b[section][k]:
                    out.append(f"{section}.{k}: {a.get(section, {}).get(k)!r} -> {b[section][k]!r}")
    return out


# ------------------------------------------------------------------------- the context
@dataclass
class RunContext:
    """What every stage of one run shares: config, data, statistics, text assets, items."""

    cfg: RunConfig
    folder: HumanML3DFolder
    run_dir: Path
    mean: np.ndarray
    std: np.ndarray
    vectors: object
    tagger: object
    hashes: dict
    items: dict = field(default_factory=dict)

    def split_items(self, split: str) -> list[MotionItem]:
        if split not in self.items:
            self.items[split] = items_for(self.folder, split, self.cfg.data, seed=self.cfg.train.seed)
        return self.items[split]


def open_data(data) -> HumanML3DFolder:
    """A dataset folder from a path (clear error when it is not one)."""
    if isinstance(data, HumanML3DFolder):
        return data
    if data is None or str(data) == "":
        raise T2MLabError("no dataset folder given; pass --data DIR (a HumanML3D-layout folder, e.g. from "
                          "`python -m t2mlab data synth --out DIR`)")
    return HumanML3DFolder(data)


def vectors_for(cfg: RunConfig, train_items: list[MotionItem], split_items=None, *, seed: int | None = None):
    """A run's (or the evaluator's) word vectors. PPMI vectors are computed from the training
    captions, seeded by ``seed`` (default ``train.seed``). A GloVe file is read for the words
    of every split's captions (``split_items(split)`` where given): the vectors are pretrained,
    so a word first seen in a val or test caption keeps its own vector (and its motion-word POS
    category) instead of becoming unk, like the official vocabulary, which is shared by all
    splits and datasets. ``our_vab:DIR`` is read whole."""
    seed = cfg.train.seed if seed is None else int(seed)
    from t2mlab.text.vectors import load_vectors

    tokens = [c.tokens for it in train_items for c in it.captions]
    source = cfg.text.vectors
    if source == "ppmi":
        return load_vectors("ppmi_svd", train_tokens=tokens, dim=cfg.text.word_dim, seed=seed, cache_dir=None)
    kind, path = _check_vectors_source(cfg)
    if kind == "glove" and split_items is not None:
        for split in ("val", "test"):
            try:
                tokens += [c.tokens for it in split_items(split) for c in it.captions]
            except T2MLabError:
                pass  # a dataset without that split
    return load_vectors(path, train_tokens=tokens if kind == "glove" else None, dim=cfg.text.word_dim, seed=seed)


def _check_vectors_source(cfg: RunConfig) -> tuple[str, str]:
    """``text.vectors`` as (kind, path), the path checked to exist (before a run folder is made)."""
    kind, _, path = cfg.text.vectors.partition(":")
    if kind != "ppmi" and not Path(path).exists():
        raise T2MLabError(f"text.vectors points at {path!r}, which does not exist; fix the path or use text.vectors=ppmi")
    if kind == "our_vab" and not Path(path).is_dir():
        raise T2MLabError(f"text.vectors=our_vab:{path} needs the folder that holds our_vab_data.npy and the two "
                          f"pickles, but {path} is a file; pass that folder (or glove:FILE for a GloVe text file)")
    if kind == "glove" and Path(path).is_dir():
        raise T2MLabError(f"text.vectors=glove:{path} needs a GloVe text file, but {path} is a folder; pass the .txt "
                          "file (or our_vab:DIR for the official vocabulary folder)")
    return kind, path


def prepare_run(cfg: RunConfig, data, run_dir, *, data_fingerprint: str | None = None) -> RunContext:
    """Create or reopen a run folder for ``cfg`` and return the shared ``RunContext``.

    Refuses (T2MLabError) when a stage already in the folder was trained with other settings.
    Writes config.json, provenance.json, meta/{mean,std}.npy, tagger.json and vectors.*
    (the last three only when missing or made for other data/text settings). The device and
    the word-vector path are checked before anything is written, so a refused config leaves an
    existing run's config.json as it was; a new folder that fails while being set up is removed.
    """
    from t2mlab.config import resolve_device
    from t2mlab.provenance import data_fingerprint as fingerprint

    folder = open_data(data)
    if folder.dim != cfg.data.dim_pose:
        raise T2MLabError(f"the data in {folder.root} is {folder.dataset} ({folder.dim} features) but the config says "
                          f"data.dataset={cfg.data.dataset}; pass --set data.dataset={folder.dataset}")
    run_dir = Path(run_dir)
    if run_dir.exists() and not run_dir.is_dir():
        raise T2MLabError(f"{run_dir} exists and is not a folder; choose another --out")
    if run_dir.is_dir() and any(run_dir.iterdir()) and not (run_dir / "config.json").is_file():
        raise T2MLabError(f"{run_dir} is a non-empty folder that is not a t2mlab run (no config.json); choose a new "
                          "--out so nothing in it is overwritten")
    from t2mlab.io import check_output_folder

    check_output_folder(run_dir, "the run folder")  # writable (the command line checked it; the library too)
    signature = _stat_signature(folder.root)
    fp = data_fingerprint or _cached_fingerprint(run_dir, signature) or fingerprint(folder.root)
    hashes = stage_hashes(cfg, fp)
    old_cfg = None
    if (run_dir / "config.json").is_file():
        try:
            old_cfg = from_json((run_dir / "config.json").read_text())
        except T2MLabError:
            old_cfg = None
    for stage in STAGES:
        stored = done_hash(run_dir, stage)
        if stored is None and (run_dir / stage / "checkpoint.pt").is_file():
            state = load_stage(run_dir, stage)
            stored = state.get("hash") if state else None
        if stored is not None and stored != hashes[stage]:
            changes = _diff(old_cfg, cfg) if old_cfg is not None else []
            what = "; ".join(changes[:6]) if changes else "the data folder's contents or a setting it depends on"
            raise T2MLabError(
                f"run folder {run_dir} holds the {stage} stage trained with another config ({what}); use a new --out, "
                f"or rerun with the same --preset/--set flags as before, or delete {run_dir / stage} to retrain it")
    resolve_device(cfg)  # e.g. train.device=cuda without CUDA: refused before config.json is rewritten
    _check_vectors_source(cfg)
    fresh = not run_dir.exists()
    try:
        return _set_up_run(cfg, folder, run_dir, fp, signature, hashes)
    except BaseException:
        if fresh:  # nothing of a half-made run is left behind
            shutil.rmtree(run_dir, ignore_errors=True)
        raise


def _set_up_run(cfg: RunConfig, folder, run_dir: Path, fp: str, signature, hashes: dict) -> RunContext:
    """``prepare_run``'s writing part, once every check has passed."""
    from t2mlab.provenance import code_revision, machine_info
    from t2mlab.text.tokenize import run_tagger
    from t2mlab.text.vectors import WordVectors

    run_dir.mkdir(parents=True, exist_ok=True)
    cfg_to_save = dataclasses.replace(cfg, data=dataclasses.replace(cfg.data, path=str(Path(folder.root).resolve())))
    save_config(run_dir, cfg_to_save)

    ctx = RunContext(cfg=cfg, folder=folder, run_dir=run_dir, mean=None, std=None, vectors=None, tagger=None,
                     hashes=hashes)
    assets_file = run_dir / "assets.json"
    have = assets_file.is_file() and read_json(assets_file, "assets record").get("hash") == hashes["assets"] and all(
        (run_dir / p).is_file() for p in ("meta/mean.npy", "meta/std.npy", "tagger.json", "vectors.npy", "vectors.json"))
    if have:
        ctx.mean, ctx.std = load_meta_stats(run_dir, cfg)
        ctx.vectors = WordVectors.load(run_dir, "vectors", fix=assets_fix(run_dir))
        ctx.tagger = run_tagger(run_dir, fix=assets_fix(run_dir))
    else:
        assets_file.unlink(missing_ok=True)  # first: a kill while the assets are rewritten leaves no stale marker
        ctx.mean, ctx.std = run_mean_std(folder, cfg)
        save_npy(run_dir / "meta" / "mean.npy", ctx.mean)
        save_npy(run_dir / "meta" / "std.npy", ctx.std)
        train = ctx.split_items("train")
        # spaCy where the extra is installed (the paper's tagger), else learned from these captions
        ctx.tagger = run_tagger(run_dir, [c for it in train for c in it.captions], seed=cfg.train.seed)
        ctx.vectors = vectors_for(cfg, train, ctx.split_items)
        ctx.vectors.save(run_dir, "vectors")
        write_json(assets_file, {"hash": hashes["assets"]})
    revision, written = code_revision(), time.strftime("%Y-%m-%dT%H:%M:%S%z")
    write_json(run_dir / "provenance.json", {
        "code_revision": revision, "data": str(Path(folder.root).resolve()), "data_fingerprint": fp,
        "data_stat_signature": signature,
        "config_hash": config_hash(cfg_to_save), "stage_hashes": hashes, "machine": machine_info(),
        "tagger": getattr(ctx.tagger, "name", type(ctx.tagger).__name__),  # "spacy" or the learned tagger's
        "written": written,
        # the top-level fields describe the latest opening; the first one is kept here
        "created": _first_opening(run_dir) or {"code_revision": revision, "written": written},
    })
    return ctx


def _stored_provenance(run_dir) -> dict:
    """The run folder's provenance.json as it stands, or {} when there is none or it is damaged
    (it is then rewritten whole)."""
    path = Path(run_dir) / "provenance.json"
    if not path.is_file():
        return {}
    try:
        prov = read_json(path, "provenance")
    except T2MLabError:
        return {}
    return prov if isinstance(prov, dict) else {}


def _first_opening(run_dir: Path) -> dict | None:
    """The ``created`` record (code revision, time) of a run folder's existing provenance.json, or None.

    Older folders lack ``created``: their recorded opening stands in for it."""
    prov = _stored_provenance(run_dir)
    first = prov.get("created")
    if isinstance(first, dict) and "code_revision" in first:
        return {"code_revision": first["code_revision"], "written": first.get("written")}
    if "code_revision" in prov:
        return {"code_revision": prov["code_revision"], "written": prov.get("written")}
    return None


def assets_fix(run_dir) -> str:
    """The remedy for a damaged run asset (meta statistics, tagger, word vectors): they are
    rebuilt, identically, from the data by the next `train` once ``assets.json`` is gone."""
    run_dir = Path(run_dir)
    return (f"delete {run_dir / 'assets.json'} and rerun {train_command(run_dir)} to rebuild the run's statistics, "
            "tagger and word vectors from the data (trained stages are kept)")


def load_meta_stats(run_dir, cfg: RunConfig) -> tuple[np.ndarray, np.ndarray]:
    """The run's ``meta/mean.npy`` and ``meta/std.npy``, checked against ``cfg.data.dim_pose``.

    A damaged file (wrong shape, NaN or inf, a zero or negative std) is a ``T2MLabError``
    with the fix: deleting ``RUN/assets.json`` makes the next ``train`` rebuild the run's
    statistics, tagger and vectors from the data (trained stages are kept). Shapes: -> (D,), (D,).
    """
    from t2mlab.io import load_npy

    run_dir = Path(run_dir)
    fix = assets_fix(run_dir)
    out = []
    for name in ("mean", "std"):
        path = run_dir / "meta" / f"{name}.npy"
        arr = load_npy(path, f"meta {name}", missing_hint=fix, damaged_hint=fix)
        if arr.shape != (cfg.data.dim_pose,):
            raise T2MLabError(f"{path} has shape {arr.shape}, expected ({cfg.data.dim_pose},) for "
                              f"data.dataset={cfg.data.dataset}, so the run folder is damaged; {fix}")
        if not np.issubdtype(arr.dtype, np.floating) or not np.isfinite(arr).all() or (name == "std" and (arr <= 0).any()):
            raise T2MLabError(f"{path} holds non-finite{' or non-positive' if name == 'std' else ''} values, so the "
                              f"run folder is damaged; {fix}")
        out.append(np.asarray(arr, dtype=np.float32))
    return out[0], out[1]


def _stat_signature(root: Path) -> str:
    """Hash of the data files' names, sizes and modification times (cheap, unlike the content hash)."""
    h = hashlib.sha256()
    root = Path(root)
    for pattern in ("*.txt", "*.npy", "*/*.npy", "*/*.txt"):
        for p in sorted(root.glob(pattern)):
            if p.is_file():
                st = p.stat()
                h.update(f"{p.relative_to(root)}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def _cached_fingerprint(run_dir: Path, signature: str) -> str | None:
    # the content fingerprint reads every byte of the data (seconds for the default corpus,
    # minutes for HumanML3D); reuse the run's recorded one while no file changed on disk
    prov = _stored_provenance(run_dir)
    return prov.get("data_fingerprint") if prov.get("data_stat_signature") == signature else None


# ------------------------------------------------------------------------- the pipeline
def train_run(cfg: RunConfig, data_dir, run_dir, stages=STAGES, progress: bool | str = True, *,
              checkpoint_every: int = 200, hook=None) -> dict:
    """Train the requested stages in pipeline order; returns ``{stage: summary}``.

    DONE stages with an unchanged config are reused (their summary is returned with
    ``"reused": True``); an interrupted stage resumes from its checkpoint. ``progress``: True
    for progress bars, ``"log"`` for plain lines on stderr (``LogLines``), False for neither.
    """
    from t2mlab.train.autoencoder import train_autoencoder
    from t2mlab.train.length import train_length_estimator
    from t2mlab.train.vae import train_vae

    if isinstance(stages, str):
        stages = (stages,)
    unknown = [s for s in stages if s not in STAGES]
    if unknown:
        raise T2MLabError(f"unknown stage {unknown[0]!r}; choose from {', '.join(STAGES)} (or leave --stage out for all)")
    fresh = not Path(run_dir).exists()
    ctx = prepare_run(cfg, data_dir if data_dir not in (None, "") else cfg.data.path, run_dir)
    if "vae" in stages and done_hash(run_dir, "vae") != ctx.hashes["vae"]:
        from t2mlab.train.vae import curriculum_datasets, require_a_full_batch

        # an impossible VAE batch is refused before the autoencoder and length stages, not after them
        try:
            require_a_full_batch(cfg, curriculum_datasets(cfg, ctx)["train"])
        except T2MLabError:
            if fresh:  # the folder this call set up holds nothing trained yet
                shutil.rmtree(run_dir, ignore_errors=True)
            raise
    fns = {"autoencoder": train_autoencoder, "length": train_length_estimator, "vae": train_vae}
    out = {}
    for stage in STAGES:  # pipeline order whatever the order asked
        if stage == "autoencoder" and not cfg.vae.snippets and len(stages) > 1:
            out[stage] = {"skipped": "vae.snippets=false (w/o SnC) trains no snippet autoencoder"}
            continue
        if stage in stages:
            out[stage] = fns[stage](cfg, ctx.folder, run_dir, progress=progress, ctx=ctx,
                                    checkpoint_every=checkpoint_every, hook=hook)
    return out


def run_record(run_dir) -> dict:
    """What a result made with a run folder should record about it: each finished stage's hash,
    steps and how it was trained (its DONE marker), and the data it was trained on (provenance.json).

    ``{"stages": {stage: {"hash", "steps", "threads_during_training", "trained"}}, "trained_on":
    {"data", "data_fingerprint"} or None}``.
    """
    from t2mlab.io import read_json

    run_dir = Path(run_dir)
    stages = {}
    for stage in STAGES:
        if done_hash(run_dir, stage, remove_stale=False) is not None:  # reading a run changes nothing in it
            done = read_json(run_dir / stage / "DONE", "stage marker")
            stages[stage] = {k: done.get(k) for k in ("hash", "steps", "threads_during_training", "trained")}
    prov = run_dir / "provenance.json"
    trained_on = None
    if prov.is_file():
        info = read_json(prov, "run provenance")
        trained_on = {k: info.get(k) for k in ("data", "data_fingerprint")}
    return {"stages": stages, "trained_on": trained_on}


def cli_train(data, out, preset_name: str = "lab", stage: str | None = None, overrides=(), progress: bool | str = True) -> int:
    """``python -m t2mlab train --data DIR --out RUN --preset lab [--stage S] [--set k=v ...]``."""
    flags = {"preset": "--preset NAME (--set preset= would only relabel the other preset's numbers)",
             "data.path": "--data DIR (the folder given there is the one trained on)"}
    for item in overrides or ():
        key = str(item).split("=", 1)[0].strip()
        if key in flags:
            raise T2MLabError(f"--set {item} is not a setting of the run; use {flags[key]}.")
    cfg = preset(preset_name, list(overrides or ()))
    stages = STAGES if stage in (None, "", "all") else (stage,)
    t0 = time.perf_counter()
    summaries = train_run(cfg, data, out, stages=stages, progress=progress)
    for name, s in summaries.items():
        if s.get("skipped"):
            print(f"{name}: skipped ({s['skipped']})")
            continue
        how = "reused" if s.get("reused") else f"{s.get('steps', 0)} steps, {s.get('seconds', 0):.0f} s"
        extra = f", final {s['final']}" if s.get("final") else ""
        print(f"{name}: {how}{extra}")
    print(f"run folder {out} ready ({time.perf_counter() - t0:.0f} s)")
    return 0


__all__ = ["RunContext", "stage_hashes", "prepare_run", "run_record", "assets_fix", "load_meta_stats", "open_data", "train_run",
           "cli_train"]
