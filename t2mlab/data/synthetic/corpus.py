"""Assemble and write the procedural corpus in the HumanML3D layout (t2mlab's default data).

For every base motion ``i`` (id ``%06d``) a generator seeded by ``(seed, i)`` draws the
performer, the action sequence and three captions; the joints go through the same path as
real clips -- ``representation.joints_to_features`` (the official ``process_file``, float32
as official) for ``new_joint_vecs`` and ``features_to_joints`` (``recover_from_ric``) for
``new_joints``.  Every motion gets an ``M``-prefixed mirror (``mirror_joints`` /
``mirror_caption``, as HumanML3D's ``raw_pose_processing`` builds them) in the same split;
splits are 0.8 / 0.05 / 0.15 of the base ids, and Mean/Std are the HumanML3D statistics
over every file (``normalize.mean_std``).  Because each motion has its own seed the files
do not depend on the order or the number of worker processes: the same seed gives
byte-identical files.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from t2mlab.data.captions import Caption
from t2mlab.data.humanml3d import HumanML3DFolder, make_splits, write_dataset
from t2mlab.data.synthetic.config import SynthConfig
from t2mlab.data.synthetic.language import make_captions, mirror_caption_obj
from t2mlab.data.synthetic.motion import SynthMotion, synthesize
from t2mlab.errors import T2MLabError
from t2mlab.representation import features_to_joints, joints_to_features, mirror_joints

DEFAULT_MOTIONS = 3000
MAX_MOTIONS = 1_000_000


@dataclass
class CorpusItem:
    """One base motion with its mirror, ready to write."""

    motion_id: str
    features: np.ndarray  # (T-1, 263) float32
    joints: np.ndarray  # (T-1, 22, 3) float32 (recover_from_ric of the features)
    captions: list[Caption]
    m_features: np.ndarray
    m_joints: np.ndarray
    m_captions: list[Caption]
    motion: SynthMotion | None = None


def motion_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of base motion ``index``: independent of every other motion."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def _features(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    feats = joints_to_features(joints.astype(np.float32), "t2m")  # (T-1, 263) float32 path, as official
    return feats, features_to_joints(feats, "t2m")  # (T-1, 22, 3)


def make_item(index: int, seed: int, cfg: SynthConfig = SynthConfig(), keep_motion: bool = False) -> CorpusItem:
    """Generate base motion ``index`` of the corpus with seed ``seed``, and its mirror."""
    rng = motion_rng(seed, index)
    motion = synthesize(rng, cfg)
    actions = [p.action for p in motion.plan]
    captions = make_captions(actions, rng, n=cfg.captions_per_motion, specificity=cfg.caption_specificity,
                             vague_rate=cfg.vague_caption_rate)
    feats, joints = _features(motion.joints)
    m_feats, m_joints = _features(mirror_joints(motion.joints))
    return CorpusItem(
        motion_id=f"{index:06d}", features=feats, joints=joints, captions=captions,
        m_features=m_feats, m_joints=m_joints, m_captions=[mirror_caption_obj(c) for c in captions],
        motion=motion if keep_motion else None,
    )


def _make_chunk(args):
    indices, seed, cfg = args
    return [make_item(i, seed, cfg) for i in indices]


def build_items(motions: int, seed: int, cfg: SynthConfig = SynthConfig(), *, progress: bool = True,
                workers: int = 1) -> list[CorpusItem]:
    """Generate ``motions`` base motions (in index order) with a progress bar."""
    from tqdm import tqdm  # plain text bar: works in terminals and notebooks without ipywidgets

    bar = tqdm(total=motions, desc="synthesising motions", unit="motion", disable=not progress)
    items: list[CorpusItem] = []
    if workers <= 1:
        for i in range(motions):
            items.append(make_item(i, seed, cfg))
            bar.update(1)
    else:
        from concurrent.futures import ProcessPoolExecutor

        chunk = 25
        jobs = [(list(range(s, min(s + chunk, motions))), seed, cfg) for s in range(0, motions, chunk)]
        # never more processes than chunks or cores (each one costs a fork and its memory)
        with ProcessPoolExecutor(max_workers=max(1, min(workers, len(jobs), os.cpu_count() or 1))) as pool:
            for part in pool.map(_make_chunk, jobs):  # map keeps the order: results do not depend on workers
                items.extend(part)
                bar.update(len(part))
    bar.close()
    return items


def _check_args(out_dir, motions: int, seed: int, config, workers: int = 1, overwrite: bool = False) -> Path:
    """Every argument, and the output folder (writable; no dataset in it unless ``overwrite``),
    before the minutes of synthesis."""
    from t2mlab.data.humanml3d import check_no_dataset
    from t2mlab.io import check_output_folder

    if not isinstance(motions, (int, np.integer)) or isinstance(motions, bool) or not 20 <= motions <= MAX_MOTIONS:
        raise T2MLabError(f"motions={motions!r} must be a whole number between 20 and {MAX_MOTIONS}; try --motions 2500.")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise T2MLabError(f"seed={seed!r} must be a whole number >= 0.")
    if not isinstance(workers, (int, np.integer)) or isinstance(workers, bool) or workers < 1:
        raise T2MLabError(f"workers={workers!r} must be a whole number >= 1; try --workers 2 on a 2-core machine.")
    if not isinstance(config, SynthConfig):
        raise T2MLabError(f"config must be a SynthConfig, got {type(config).__name__}.")
    out = check_output_folder(out_dir, "the corpus folder (--out)")
    if not overwrite:
        check_no_dataset(out)
    return out


def generate_corpus(out_dir: str | os.PathLike, *, motions: int = DEFAULT_MOTIONS, seed: int = 0,
                    config: SynthConfig = SynthConfig(), progress: bool = True, overwrite: bool = False,
                    workers: int = 1) -> Path:
    """Write the procedural corpus (``motions`` base motions + their mirrors) to ``out_dir``.

    Layout: ``new_joints/``, ``new_joint_vecs/``, ``texts/``, ``Mean.npy``, ``Std.npy`` and
    ``train/val/test/train_val/all.txt`` -- exactly what ``HumanML3DFolder`` reads.  Same
    seed and config give byte-identical files; another seed gives a different corpus.
    Returns the folder.
    """
    out = _check_args(out_dir, motions, seed, config, workers, overwrite)
    items = build_items(int(motions), int(seed), config, progress=progress, workers=workers)
    features, joints, texts = {}, {}, {}
    for it in items:
        features[it.motion_id], joints[it.motion_id], texts[it.motion_id] = it.features, it.joints, it.captions
        mid = "M" + it.motion_id
        features[mid], joints[mid], texts[mid] = it.m_features, it.m_joints, it.m_captions
    splits = make_splits([it.motion_id for it in items], np.random.default_rng(np.random.SeedSequence([int(seed), 2**31])))
    (out / SYNTH_RECORD).unlink(missing_ok=True)  # the old corpus's record must not outlive its files
    root = write_dataset(out, features=features, joints=joints, texts=texts, splits=splits, overwrite=overwrite)
    _write_record(root, motions, seed, config)
    return root


SYNTH_RECORD = "synth.json"  # how the corpus was made; not part of the HumanML3D layout or its fingerprint


def _write_record(root: Path, motions: int, seed: int, config: SynthConfig) -> None:
    """``synth.json``, written after the last data file: size, seed, generator config, code
    revision and the CPU (the floating-point rounding of the corpus depends on it). Only
    values that the same machine and code reproduce, so the folder stays byte-identical."""
    import dataclasses
    import platform

    from t2mlab.io import write_json
    from t2mlab.provenance import code_revision, cpu_model

    write_json(root / SYNTH_RECORD, {
        "generator": "t2mlab.data.synthetic", "motions": int(motions), "seed": int(seed),
        "config": dataclasses.asdict(config), "code_revision": code_revision(),
        "machine": {"cpu_model": cpu_model(), "platform": platform.platform(), "numpy": np.__version__},
    })


def corpus_stats(root: str | os.PathLike | HumanML3DFolder, split: str = "all") -> dict:
    """Length distribution and caption statistics of a dataset folder, for plots and reports.

    Returns a dict with ``lengths`` (frames per motion, np.ndarray), ``seconds`` (the same at
    the folder's frame rate: 20 fps, KIT-ML 12.5), ``caption_words`` (words per caption),
    ``captions_per_motion``, ``vocabulary`` (distinct token words), ``word_counts`` (Counter),
    ``pos_counts`` (Counter of UPOS tags), ``n_motions``, ``n_captions`` and ``hours``.
    """
    folder = root if isinstance(root, HumanML3DFolder) else HumanML3DFolder(root)
    ids = folder.split_ids(split)
    lengths, cap_words, per_motion = [], [], []
    words, tags = Counter(), Counter()
    for mid in ids:
        lengths.append(folder.num_frames(mid))
        caps = folder.captions(mid)
        per_motion.append(len(caps))
        for c in caps:
            cap_words.append(len(c.tokens))
            for w, p in zip(c.words, c.tags):
                words[w] += 1
                tags[p] += 1
    lengths = np.asarray(lengths)
    return {
        "n_motions": len(ids),
        "n_captions": int(sum(per_motion)),
        "lengths": lengths,
        "seconds": lengths / folder.fps,
        "hours": float(lengths.sum() / folder.fps / 3600.0),
        "caption_words": np.asarray(cap_words),
        "captions_per_motion": np.asarray(per_motion),
        "vocabulary": len(words),
        "word_counts": words,
        "pos_counts": tags,
    }


def cli_data_synth(out: str | os.PathLike, motions: int | None = None, seed: int = 0, force: bool = False,
                   workers: int = 1) -> int:
    """``python -m t2mlab data synth --out DIR [--motions N] [--seed S] [--force] [--workers K]``; exit code."""
    motions = DEFAULT_MOTIONS if motions is None else motions
    t0 = time.perf_counter()
    root = generate_corpus(out, motions=motions, seed=seed, progress=True, overwrite=force, workers=workers)
    dt = time.perf_counter() - t0
    stats = corpus_stats(root)
    print(
        f"wrote {stats['n_motions']} motions ({motions} + mirrors), {stats['n_captions']} captions, "
        f"{stats['hours']:.2f} h of motion to {root} in {dt:.1f} s ({motions / dt:.1f} base motions/s); "
        f"lengths {int(stats['lengths'].min())}-{int(stats['lengths'].max())} frames, "
        f"vocabulary {stats['vocabulary']} words"
    )
    return 0
