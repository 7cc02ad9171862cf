"""The T2M evaluation protocol: replications of the five metrics with 95% intervals (paper §5.1.1).

Official ``final_evaluations.py`` (official-t2m-code.md §10, §11.2-11.3), per replication:

1. **Generation pass**: one pass over the test split (``Text2MotionDatasetV2`` draws: a
   random caption and a double-coin length per item); each item is generated once from its
   caption, its length either sampled by text2length (the paper's "Ours",
   ``length_protocol="estimated"``: ``multinomial`` over the 50 bins, redrawn up to twice
   while under ``generate.min_mov_length``) or the item's ground-truth length ("Ours w/ real
   length", ``"real"``). The generated motions stay NORMALISED and are zero-padded to 196.
2. **MultiModality set**: ``mm_num_samples`` (100) items, each generated
   ``mm_num_repeats`` (30) times with a newly sampled length; the first of the 30 is the
   item's sample of the main pass, as in the official code.
3. **Ground truth**: the test loader is iterated twice more with fresh random captions and
   crops: the first pass gives the "real motions" row (R-precision, MultiModal distance,
   Diversity), the second the Gaussian that every FID (the real row's too) is measured
   against -- hence a real-vs-real FID a little above 0.
4. **Metrics**: shuffled pools of ``batch_size`` (32), the last partial pool dropped
   (``metrics.matching_metrics_pooled``); FID and Diversity on the embeddings of the same
   pools (the official loaders drop the last batch); MultiModality on (100, 30, H).

The summary is ``mean +- 1.96 std / sqrt(R)`` with the population std (``stats.ci95`` via
``stats.summarize``), R = 20 by default. Every replication's seed is recorded.

Deliberate differences, none of which changes what is measured:

- Generation is batched (the official code generates one item at a time). Batch
  composition only matters through attention over padded words: with ``vae.attention_mask``
  on (t2mlab's default) padded words get zero weight; with it off (the official model) the
  batches are grouped by caption length, so every item sees exactly the words it would see
  alone. The decoder runs once per distinct length on exactly that item's codes, as if it
  had been decoded alone. Items are batched by length to save steps.
- Embeddings are computed for the whole pass at once (per-item results do not depend on the
  batch: the encoders pack their inputs) and cut into shuffled pools afterwards, which is
  distributed exactly like the official shuffled ``drop_last`` loader.
- All models evaluated together share one replication's ground-truth passes and its
  generation-pass captions and lengths (common random numbers), and a model's numbers do
  not depend on which other models are evaluated beside it or in which order.
- The mm_k - 1 extra MultiModality samples of all mm_n texts are generated together, each
  with its own newly drawn length ("real": the item's ground-truth length every time, as
  the official code).
- A run normalised with other statistics than the evaluator's has its motions mapped into
  the evaluator's normalisation (officially the two are the same meta statistics, and
  nothing is done -- generated motions are never de-normalised for the evaluator).
- Everything is seeded: the same ``seed`` gives identical results, with any number of
  ``workers`` (replications run in separate processes).

Shapes: N test items, H co-embedding size, K = ``mm_num_repeats`` samples per text.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from t2mlab.config import to_dict
from t2mlab.data.humanml3d import HumanML3DFolder
from t2mlab.data.items import items_for
from t2mlab.data.synthetic.corpus import SYNTH_RECORD
from t2mlab.errors import T2MLabError, warn
from t2mlab.eval import journal as J
from t2mlab.eval import metrics as M
from t2mlab.eval.metrics import DIRECTION, GT_NAME, LABELS, METRICS
from t2mlab.eval.evaluator import EvaluatorHandle, load_evaluator, train_evaluator, vectors_sha256
from t2mlab.eval.stats import summarize
from t2mlab.generate import MotionGenerator, check_device, no_estimator_message
from t2mlab.io import write_json
from t2mlab.provenance import code_revision, data_fingerprint, machine_info
from t2mlab.train.loop import mix_seed

GEN_BATCH = 256  # items per generation batch (speed only)
LENGTH_PROTOCOLS = ("estimated", "real")


def _as_generators(run_or_generator, device: str | None = None) -> list[MotionGenerator]:
    """The MotionGenerators to evaluate; run folders are loaded on ``device`` (None: each run's
    ``train.device``), given MotionGenerators stay where they are."""
    if isinstance(run_or_generator, MotionGenerator):
        return [run_or_generator]
    if isinstance(run_or_generator, dict):
        return [g if isinstance(g, MotionGenerator) else MotionGenerator.from_run(g, name=str(name), device=device)
                for name, g in run_or_generator.items()]
    if isinstance(run_or_generator, (list, tuple)):
        return [g for r in run_or_generator for g in _as_generators(r, device)]
    if isinstance(run_or_generator, (str, Path)):
        return [MotionGenerator.from_run(run_or_generator, device=device)]
    raise T2MLabError("evaluate needs a run folder, a MotionGenerator, or a list/dict of them; "
                      f"got {type(run_or_generator).__name__}")


# ----------------------------------------------------------------------------- passes


@dataclass
class _Pass:
    """One pass over the test dataset: per-item caption tensors, lengths, motion embeddings."""

    word_emb: np.ndarray  # (N, L, E)
    pos_onehot: np.ndarray  # (N, L, P)
    cap_len: np.ndarray  # (N,)
    m_len: np.ndarray  # (N,)
    motion_emb: np.ndarray | None  # (N, H), when an evaluator was given
    index: np.ndarray  # (N,) dataset index of each row


def _read_pass(dataset, epoch: int, evaluator: EvaluatorHandle | None = None, chunk: int = 256) -> _Pass:
    """Every item of ``dataset`` once, with the draws of ``epoch``, in index order.

    With ``evaluator``, each chunk's zero-padded motions are embedded at once and dropped
    (a whole pass of 196-frame motions would be hundreds of MB). Chunks follow the item
    order, which ``build_items`` sorts by length, so the crops of ``embed_motions`` are short.
    """
    from t2mlab.train.dataset import make_loader

    keys = ("word_emb", "pos_onehot", "cap_len", "m_len", "index")
    parts = {k: [] for k in keys + ("motion_emb",)}
    for batch in make_loader(dataset, chunk, seed=0, epoch=epoch, shuffle=False, drop_last=False):
        for k in keys:
            parts[k].append(batch[k].numpy())
        if evaluator is not None:
            parts["motion_emb"].append(evaluator.embed_motions(batch["motion"], batch["m_len"]))
    cat = {k: np.concatenate(v) if v else None for k, v in parts.items()}
    order = np.argsort(cat["index"], kind="stable")  # collate sorts each chunk by cap_len: undo it
    return _Pass(*(None if cat[k] is None else cat[k][order]
                   for k in ("word_emb", "pos_onehot", "cap_len", "m_len", "motion_emb", "index")))


def _pool_rows(n: int, pool: int, rng: np.random.Generator) -> np.ndarray:
    """Shuffled rows cut to full pools (the official shuffled loader with drop_last)."""
    if n < pool:
        raise T2MLabError(f"the test split has {n} items, fewer than one pool of {pool}; "
                          "use a bigger corpus or a smaller batch_size")
    return rng.permutation(n)[: (n // pool) * pool]  # (n_pools * pool,)


def _matching_row(text_emb, motion_emb, gt_stats, pool: int, diversity_times: int,
                  rng: np.random.Generator) -> dict:
    """R-precision top 1..3, MultiModal distance, FID against ``gt_stats`` and Diversity."""
    rows = _pool_rows(len(text_emb), pool, rng)
    top, mm_dist = M.matching_metrics_pooled(text_emb[rows], motion_emb[rows], pool_size=pool,
                                             top_k=M.TOP_K, rng=None)
    mu, sigma = M.activation_statistics(motion_emb[rows])
    fid = M.frechet_distance(mu, sigma, *gt_stats)
    div = M.diversity(motion_emb[rows], diversity_times, rng=rng)
    return {"top1": float(top[0]), "top2": float(top[1]), "top3": float(top[2]), "fid": fid,
            "mm_dist": float(mm_dist), "diversity": div}


def _batches_for(cap_len: np.ndarray, m_len: np.ndarray, group_by_caption: bool, size: int) -> list[np.ndarray]:
    """Row groups for batched generation: by length (fewer wasted steps), by caption length when needed."""
    order = np.lexsort((m_len, cap_len)) if group_by_caption else np.argsort(m_len, kind="stable")
    out, i = [], 0
    while i < len(order):
        j = min(i + size, len(order))
        if group_by_caption:  # never mix caption lengths: without a padding mask they change attention
            first_other = np.nonzero(cap_len[order[i:j]] != cap_len[order[i]])[0]  # rows of another length
            if first_other.size:
                j = i + int(first_other[0])
        out.append(order[i:j])
        i = j
    return out


def embed_generated(gen: MotionGenerator, ev: EvaluatorHandle, word_emb, pos_onehot, cap_len, m_len,
                    g: torch.Generator) -> tuple[np.ndarray, bool]:
    """The evaluator's embeddings of motions generated for encoded captions, as the protocol makes them.

    Every row is generated once with its own length (``MotionGenerator.generate``: batched by
    length, normalised, zero-padded to ``data.max_motion_length``), mapped into the evaluator's
    normalisation when the run's differs, and embedded with ``ev.embed_motions``. Captions must
    be encoded with the run's own word vectors (``gen.vectors``); ``g`` draws the prior's noise.
    Returns ``(emb, converted)``: ``converted`` tells whether the motions were re-normalised.

    Shapes: word_emb (N, L, E), pos_onehot (N, L, P), cap_len (N,), m_len (N,) frames -> (N, H).
    """
    group = not gen.cfg.vae.attention_mask
    emb = np.zeros((len(cap_len), ev.coemb), np.float32)
    converted = False
    for rows in _batches_for(cap_len, m_len, group, GEN_BATCH):
        motion = gen.generate(word_emb[rows], pos_onehot[rows], cap_len[rows], m_len[rows], g)  # (b, T, D)
        motion, converted = _to_evaluator_space(motion, m_len[rows], gen, ev)
        emb[rows] = ev.embed_motions(motion, m_len[rows])
    return emb, converted


def _sample_lengths(gen: MotionGenerator, word_emb, pos_onehot, cap_len, g: torch.Generator) -> np.ndarray:
    return np.concatenate([gen.sample_lengths(word_emb[i:i + GEN_BATCH], pos_onehot[i:i + GEN_BATCH],
                                              cap_len[i:i + GEN_BATCH], g)
                           for i in range(0, len(cap_len), GEN_BATCH)])


def _to_evaluator_space(motion: np.ndarray, m_len: np.ndarray, gen: MotionGenerator, ev: EvaluatorHandle):
    """Generated motions re-expressed in the evaluator's normalisation, when the two differ.

    Officially both are the Comp meta statistics, so nothing happens (generated motions are
    not de-normalised, §8 item 16); a run normalised otherwise is mapped exactly, padding kept zero.
    """
    if ev.mean is None or (np.array_equal(ev.mean, gen.mean) and np.array_equal(ev.std, gen.std)):
        return motion, False
    raw = motion * gen.std + gen.mean  # (N, T, D) features
    out = ((raw - ev.mean) / ev.std).astype(np.float32)
    out[np.arange(motion.shape[1])[None, :] >= m_len[:, None]] = 0.0  # zero padding stays zero
    return out, True


# ----------------------------------------------------------------------------- result


@dataclass
class EvalResult:
    """Per-replication records, their summary and the provenance of one protocol run.

    ``records``: tidy dicts ``{model, variant, seed, replication, eval_seed, metric, value}``
    (``variant`` = ``model`` and ``seed`` = the run's training seed, so ``stats.summarize``
    and ``stats.compare_to_reference`` take them as they are; ``eval_seed`` is the
    replication's seed). ``summary``: ``stats.summarize`` rows (mean, ci95 half-width, n ...).
    """

    records: list[dict]
    summary: list[dict]
    provenance: dict
    replications: list[dict]

    def __repr__(self) -> str:
        """The table and a line of what it covers (the dataclass default prints every record)."""
        n = len({r["replication"] for r in self.records})
        return (f"EvalResult({n} replication{'s' if n != 1 else ''}, {len(self.records)} records in .records, "
                f"the rows below in .summary, where they came from in .provenance)\n{self.table()}")

    def to_dict(self) -> dict:
        return {"records": self.records, "summary": self.summary, "provenance": self.provenance,
                "replications": self.replications}

    def save(self, path) -> Path:
        """Write the result as JSON atomically."""
        write_json(path, self.to_dict())
        return Path(path)

    def value(self, model: str, metric: str) -> tuple[float, float | None]:
        """(mean, ci95 half-width) of one cell of the summary."""
        for row in self.summary:
            if row["variant"] == model and row["metric"] == metric:
                return row["mean"], row["ci95"]
        raise T2MLabError(f"no summary for model {model!r} and metric {metric!r}; "
                          f"models are {sorted({r['variant'] for r in self.summary})}")

    def table(self) -> str:
        """The summary as a text table in the paper's layout (mean +- ci95 per cell)."""
        models = list(dict.fromkeys(r["variant"] for r in self.summary))
        cells = {(r["variant"], r["metric"]): r for r in self.summary}
        head = ["model"] + [LABELS[m] for m in METRICS]
        lines = [head]
        for model in models:
            row = [model]
            for m in METRICS:
                c = cells.get((model, m))
                if c is None:
                    row.append("-")
                elif c["ci95"] is None:
                    row.append(f"{c['mean']:.3f}")
                elif c.get("n", 2) < 2:  # one replication: the interval is undefined, not zero
                    row.append(f"{c['mean']:.3f} ±n/a")
                else:
                    row.append(f"{c['mean']:.3f} ±{c['ci95']:.3f}")
            lines.append(row)
        widths = [max(len(r[i]) for r in lines) for i in range(len(head))]
        return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in lines)


# ----------------------------------------------------------------------------- protocol


#: protocol sizes: (Python argument, CLI flag of ``python -m t2mlab evaluate``)
_FLAGS = {"batch_size": "--batch-size", "mm_num_samples": "--mm-num-samples", "diversity_times": "--diversity-times"}


def min_test_items(pool: int, mm_n: int, diversity_times: int) -> int:
    """The fewest test items the protocol sizes allow: one full pool, ``mm_n`` MultiModality
    texts, and more than ``diversity_times`` embeddings in the full pools (the last partial
    pool is dropped)."""
    return max(pool, mm_n, (diversity_times // pool + 1) * pool)


def synth_test_items(motions: int) -> int:
    """Test items of the synthetic corpus of ``motions`` base motions (``data synth --motions N``).

    Its base ids are split 0.8 / 0.05 / 0.15 (``make_splits``), each mirror beside its
    original, so the test split holds 2 x round(0.15 N) motions; every synthetic clip (40..196
    frames) passes the length filter.
    """
    from t2mlab.data.humanml3d import make_splits

    return len(make_splits([str(i) for i in range(int(motions))], 0)["test"])


def synth_motions_for(test_items: int) -> int | None:
    """The fewest base motions of ``data synth --motions N`` whose test split has ``test_items`` items
    (None when even the largest corpus is too small)."""
    from t2mlab.data.synthetic.corpus import MAX_MOTIONS

    lo, hi = 20, min(MAX_MOTIONS, 4 * int(test_items) + 100)  # about 0.3 N test items: 4x is plenty
    if synth_test_items(hi) < test_items:
        return None
    while lo < hi:  # the test split grows with N
        mid = (lo + hi) // 2
        lo, hi = (mid + 1, hi) if synth_test_items(mid) < test_items else (lo, mid)
    return lo


def check_protocol_sizes(n_items: int, where, *, pool: int, mm_n: int, mm_k: int, diversity_times: int,
                         mm_times: int, spec: bool = False, synthetic: bool = True) -> None:
    """Every size of the protocol against the test split, at once, before any work.

    One ``T2MLabError`` lists every unmet requirement with the minimum number of test items
    and both fixes: a bigger corpus (how many ``data synth`` motions give it) or sizes that
    fit this split, as CLI flags and as Python arguments -- or, with ``spec=True`` (an
    ablation spec), as its ``[data] motions`` and ``[protocol]`` keys. ``synthetic=False`` (a real
    dataset folder, or a spec's ``[data] path``): a bigger corpus is a bigger test split, not a
    ``data synth`` command, which writes the embedded corpus.
    """
    if mm_k <= mm_times:
        raise T2MLabError(f"MultiModality needs more than mm_times={mm_times} samples per text, but "
                          f"mm_num_repeats={mm_k}; pass a larger mm_num_repeats or a smaller mm_times")
    unmet = []
    if n_items < pool:
        unmet.append(f"one full pool of batch_size={pool}")
    if mm_n > n_items:
        unmet.append(f"mm_num_samples={mm_n} distinct texts")
    if (n_items // pool) * pool <= diversity_times:
        unmet.append(f"more than diversity_times={diversity_times} embeddings in full pools of {pool} "
                     f"(it has {(n_items // pool) * pool})")
    if not unmet:
        return
    need = min_test_items(pool, mm_n, diversity_times)
    motions = synth_motions_for(need) if synthetic else None  # a real dataset cannot be synthesised bigger
    if not synthetic:
        bigger = f"a test split of at least {need} items"
    elif motions is None:
        bigger = "a bigger corpus"
    elif spec:
        bigger = f"a bigger corpus ([data] motions = {motions} gives {need} test items)"
    else:
        bigger = f"a bigger corpus (`python -m t2mlab data synth --motions {motions}` gives {need} test items)"
    smaller = None
    if n_items >= 2:
        p2 = min(pool, n_items)
        fit = {"batch_size": p2, "mm_num_samples": min(mm_n, n_items),
               "diversity_times": min(diversity_times, (n_items // p2) * p2 - 1)}
        fit = {k: v for k, v, old in zip(fit, fit.values(), (pool, mm_n, diversity_times)) if v != old}
        if spec:
            smaller = "smaller sizes that fit ([protocol] " + ", ".join(f"{k} = {v}" for k, v in fit.items()) + ")"
        else:
            smaller = ("smaller sizes that fit (" + " ".join(f"{_FLAGS[k]} {v}" for k, v in fit.items())
                       + "; in Python " + ", ".join(f"{k}={v}" for k, v in fit.items()) + ")")
    fixes = bigger if smaller is None else f"{bigger} or {smaller}"
    raise T2MLabError(f"the test split of {where} has {n_items} items, too few for the protocol, which needs at "
                      f"least {need} ({'; '.join(unmet)}); use {fixes}")


def _check_int(name: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        flag = "--" + name.replace("_", "-")
        raise T2MLabError(f"{name} must be an integer of at least {low}, got {value!r}; pass {low} or more "
                          f"({flag} on the command line)")
    return int(value)


@dataclass
class _Setup:
    """Everything one replication needs (picklable, so that worker processes can run replications)."""

    gens: list
    ev: EvaluatorHandle
    gt_ds: object
    run_ds: dict
    gen_sha: dict
    ev_sha: str
    protocols: dict
    n_items: int
    pool: int
    mm_n: int
    mm_k: int
    mm_times: int
    diversity_times: int
    data_seed: int


def _replication(setup: _Setup, r: int, rs: int) -> tuple[dict, dict, dict]:
    """One replication: (rows {model: {metric: value}}, replication record, normalisation flags)."""
    S, ev, t0 = setup, setup.ev, time.perf_counter()
    epochs = {"generation": 3 * r, "ground_truth": 3 * r + 1, "ground_truth_fid": 3 * r + 2}
    gt_rng = np.random.default_rng([rs, 0])
    # ground truth: pass 1 (the real-motions row), pass 2 (the FID reference)
    gt1 = _read_pass(S.gt_ds, epochs["ground_truth"], ev)
    gt1_text = ev.embed_texts(gt1.word_emb, gt1.pos_onehot, gt1.cap_len)
    gt2 = _read_pass(S.gt_ds, epochs["ground_truth_fid"], ev)
    gt_stats = M.activation_statistics(gt2.motion_emb[_pool_rows(S.n_items, S.pool, gt_rng)])
    rows = {GT_NAME: _matching_row(gt1_text, gt1.motion_emb, gt_stats, S.pool, S.diversity_times, gt_rng)}
    info = {"replication": r, "seed": rs, "data_seed": S.data_seed, "epochs": epochs, "lengths": {}}
    if not S.gens:  # the real motions alone (calibrating a dataset)
        info["seconds"] = time.perf_counter() - t0
        return rows, info, {}
    # generation pass: captions and real lengths of this replication's draw
    gen_pass = _read_pass(S.gt_ds, epochs["generation"])
    gen_text = ev.embed_texts(gen_pass.word_emb, gen_pass.pos_onehot, gen_pass.cap_len)  # (N, H)
    passes = {S.ev_sha: gen_pass}
    for sha, ds in S.run_ds.items():  # same draws, captions encoded with a run's own vectors
        passes[sha] = _read_pass(ds, epochs["generation"])
    converted = {}
    for g in S.gens:
        p = passes[S.gen_sha[g.name]]
        tg = torch.Generator().manual_seed(rs)  # the same stream for every model (see module doc)
        rng = np.random.default_rng([rs, 1])
        estimated = S.protocols[g.name] == "estimated"
        m_len = _sample_lengths(g, p.word_emb, p.pos_onehot, p.cap_len, tg) if estimated else p.m_len.copy()
        motion_emb, converted[g.name] = embed_generated(g, ev, p.word_emb, p.pos_onehot, p.cap_len, m_len, tg)
        row = _matching_row(gen_text, motion_emb, gt_stats, S.pool, S.diversity_times, rng)
        # MultiModality: mm_n texts x mm_k samples, the first being the main pass's sample;
        # the other mm_k - 1 of every text are generated together (each with a new length)
        mm_rows = np.sort(rng.choice(S.n_items, S.mm_n, replace=False))
        rep_rows = np.tile(mm_rows, S.mm_k - 1)  # ((mm_k - 1) * mm_n,) repeat-major
        sub = (p.word_emb[rep_rows], p.pos_onehot[rep_rows], p.cap_len[rep_rows])
        ml = _sample_lengths(g, *sub, tg) if estimated else m_len[rep_rows]
        more, _ = embed_generated(g, ev, *sub, ml, tg)  # ((mm_k - 1) * mm_n, H)
        mm_emb = np.concatenate([motion_emb[mm_rows][None], more.reshape(S.mm_k - 1, S.mm_n, -1)])  # (K, mm_n, H)
        row["multimodality"] = M.multimodality(mm_emb.transpose(1, 0, 2), S.mm_times, rng=rng)  # (mm_n, K, H)
        rows[g.name] = row
        info["lengths"][g.name] = {"protocol": S.protocols[g.name], "mean": float(m_len.mean()),
                                   "min": int(m_len.min()), "max": int(m_len.max()), "sha256": _lengths_sha(m_len)}
    info["seconds"] = time.perf_counter() - t0
    return rows, info, converted


_WORKER_SETUP: _Setup | None = None


REPLICATION_THREADS = 1  # torch threads of every replication, whatever --workers is (see _run_replications)


def _worker_init(setup: _Setup) -> None:
    global _WORKER_SETUP
    torch.set_num_threads(REPLICATION_THREADS)  # one core per worker: the processes are the parallelism
    _WORKER_SETUP = setup


def _worker_run(args):
    r, rs = args
    return _replication(_WORKER_SETUP, r, rs)


def _run_replications(setup: _Setup, jobs: list[tuple[int, int]], workers: int):
    """Yield the result of each ``(replication, seed)`` job in order, here or in ``workers`` processes.

    A replication depends only on its index and seed, and every replication runs on one torch
    thread (``REPLICATION_THREADS``: in a worker process, and in this process too), so any
    number of workers gives the same results bit for bit (a thread count changes float rounding);
    worker processes are spawned (not forked: forking after torch has started its thread pool
    can hang).
    """
    if not jobs:
        return
    if workers <= 1 or len(jobs) == 1:
        old = torch.get_num_threads()
        torch.set_num_threads(REPLICATION_THREADS)
        try:
            for r, rs in jobs:
                yield _replication(setup, r, rs)
        finally:
            torch.set_num_threads(old)
        return
    import torch.multiprocessing as mp

    ctx = mp.get_context("spawn")
    with ctx.Pool(min(workers, len(jobs)), initializer=_worker_init, initargs=(setup,)) as pool:
        yield from pool.imap(_worker_run, jobs)


def _evaluator_space(ev: EvaluatorHandle, gens: list, folder: HumanML3DFolder):
    """The normalisation and word vectors the evaluator sees the test data in.

    Returns (evaluator handle, mean (D,), std (D,), what that normalisation is, word vectors). The
    official evaluator gets the official meta statistics of the test data (a run normalised
    otherwise has its motions converted) and needs GloVe word vectors; t2mlab's evaluator carries
    its own; else the first run's are used.
    """
    if gens and ev.source == "official" and ev.vectors is None and gens[0].cfg.text.vectors == "ppmi":
        raise T2MLabError(
            f"the official evaluator was trained on GloVe word vectors, but run {gens[0].name!r} uses "
            "text.vectors=ppmi (t2mlab's stand-in), so its captions would reach the evaluator in another word "
            "space; evaluate a run trained with text.vectors=our_vab:DIR or glove:FILE, or pass the GloVe vectors "
            "to the evaluator (t2mlab.eval.evaluator.load_evaluator(path, vectors=load_our_vab(DIR))).")
    if ev.source == "official" and ev.mean is None:
        # the Comp meta statistics the official evaluator was trained with, from this dataset: a run
        # normalised otherwise (e.g. data.official_double_division=false) has its motions converted
        from t2mlab.models.official import official_config
        from t2mlab.train.dataset import run_mean_std

        ev_mean, ev_std = run_mean_std(folder, official_config(folder.dataset))
        ev = dataclasses.replace(ev, mean=ev_mean, std=ev_std)  # the caller's handle is left as it was
        ev_norm = "official meta of the test data: Mean.npy, and Std.npy with the root and foot-contact dims /25"
    elif ev.mean is not None:
        ev_mean, ev_std, ev_norm = ev.mean, ev.std, "the evaluator's own"
    elif gens:
        ev_mean, ev_std, ev_norm = gens[0].mean, gens[0].std, f"run {gens[0].name!r}'s"
    else:
        raise T2MLabError("the evaluator carries no mean/std to normalise the real motions with; pass them to "
                          "load_evaluator(path, mean=..., std=...)")
    if gens:
        ev_vectors = ev.vectors if ev.vectors is not None else gens[0].vectors
    elif ev.vectors is None:
        raise T2MLabError("an official evaluator needs its GloVe word vectors to evaluate real motions alone; "
                          "pass them to load_evaluator(path, vectors=load_our_vab(DIR))")
    else:
        ev_vectors = ev.vectors
    return ev, ev_mean, ev_std, ev_norm, ev_vectors


def evaluate(run_or_generator, folder, evaluator=None, *, replications: int = 20, length_protocol: str | None = None,
             seed: int = 0, batch_size: int = M.POOL_SIZE, mm_num_samples: int = 100, mm_num_repeats: int = 30,
             diversity_times: int = M.DIVERSITY_TIMES, mm_times: int = M.MM_NUM_TIMES, progress: bool = True,
             cache_root=None, workers: int = 1, journal=None, reuse=(), device: str | None = None) -> EvalResult:
    """Run the replicated protocol for one run (or several) on ``folder``'s test split.

    ``run_or_generator``: a run folder, a ``MotionGenerator``, or a list / ``{name: run}``
    dict of them (all share each replication's ground truth); None evaluates the real
    motions alone (to calibrate a dataset; ``evaluator`` is then required). ``evaluator``: an
    ``EvaluatorHandle``, a path (evaluator cache folder or official ``finest.tar``), or None
    to train/load the dataset's evaluator with the first run's config (``train_evaluator``,
    cached under ``cache_root``). ``length_protocol``: ``"estimated"`` (text2length, the
    paper's "Ours"), ``"real"`` (ground-truth lengths) or None for each run's
    ``generate.length_estimator`` setting. The defaults are the official constants.
    ``workers`` > 1 runs replications in that many spawned processes (same results, about
    ``workers`` times faster on as many cores; ``python -m t2mlab`` and notebooks are fine,
    a plain script must call this under ``if __name__ == "__main__":``, as always with spawn).
    ``journal``: a file that keeps every finished replication (``eval.journal``), so that a
    killed evaluation called again with the same journal runs only the missing replications and
    gives the same result; the caller deletes it (``discard_journal``) once the result is saved.
    ``python -m t2mlab evaluate`` and the ablation runner keep one beside their result file.
    ``reuse``: journals of earlier evaluations (``eval.journal.keep_journal``); their replications
    are used where their key is this evaluation's (the same runs, evaluator, data, sizes, seed,
    code and machine), so raising ``replications`` computes only the new ones.
    ``device``: where run folders are loaded ("cpu", "cuda[:N]", "auto"; None: each run's
    ``train.device``, so a run trained on a GPU is evaluated on one unless told otherwise).
    """
    if device is not None:
        device = check_device(device)
    gens = [] if run_or_generator is None else _as_generators(run_or_generator, device)
    if not gens and run_or_generator is not None:
        raise T2MLabError("evaluate got no run to evaluate; pass a run folder")
    if not gens and evaluator is None:
        raise T2MLabError("evaluating the real motions alone needs an evaluator; pass evaluator= (a handle or path)")
    names = [g.name for g in gens]
    if len(set(names)) != len(names) or GT_NAME in names:
        raise T2MLabError(f"model names must be distinct and not {GT_NAME!r}, got {names}; pass a {{name: run}} dict")
    if length_protocol is not None and length_protocol not in LENGTH_PROTOCOLS:
        raise T2MLabError(f"length_protocol must be 'estimated' (text2length) or 'real' (ground-truth lengths), "
                          f"got {length_protocol!r}")
    protocols = {g.name: length_protocol or ("estimated" if g.cfg.generate.length_estimator else "real")
                 for g in gens}
    R = _check_int("replications", replications, 1)
    pool = _check_int("batch_size", batch_size, 2)
    mm_n = _check_int("mm_num_samples", mm_num_samples, 1)
    mm_k = _check_int("mm_num_repeats", mm_num_repeats, 2)
    diversity_times = _check_int("diversity_times", diversity_times, 1)
    mm_times = _check_int("mm_times", mm_times, 1)
    seed = _check_int("seed", seed, 0)
    if seed >= 2**32:  # the replication seeds mix 32-bit words of it: a larger seed would alias a smaller one
        raise T2MLabError(f"seed must be below 2**32, got {seed}; pick a smaller seed (--seed on the command line)")
    workers = _check_int("workers", workers, 1)
    folder = folder if isinstance(folder, HumanML3DFolder) else HumanML3DFolder(folder)
    from t2mlab.config import preset

    # data conventions (length filter, crop unit, padding) come from the first run's config
    cfg0 = gens[0].cfg if gens else preset("paper", [f"data.dataset={folder.dataset}"])
    for g in gens:
        if g.cfg.data.dim_pose != folder.dim:
            raise T2MLabError(f"run {g.name!r} is for {g.cfg.data.dim_pose}-d motions but {folder.root} holds "
                              f"{folder.dim}-d ones; evaluate it on its own dataset")
    for g in gens:
        if protocols[g.name] == "estimated" and g.length_estimator is None:
            raise T2MLabError(no_estimator_message(g.name))
    # every size against the test split before any work (the evaluator may take minutes to train)
    items = items_for(folder, "test", cfg0.data)
    check_protocol_sizes(len(items), folder.root, pool=pool, mm_n=mm_n, mm_k=mm_k, diversity_times=diversity_times,
                         mm_times=mm_times, synthetic=(folder.root / SYNTH_RECORD).is_file())
    fingerprint = data_fingerprint(folder.root)  # the test data's, recorded and compared
    if evaluator is None:
        evaluator = train_evaluator(cfg0, folder, cache_root, progress=progress)
    elif not isinstance(evaluator, EvaluatorHandle):
        evaluator = load_evaluator(evaluator, dataset=folder.dataset)
        _warn_other_data(f"the evaluator {evaluator.path}", evaluator.info.get("data"),
                         evaluator.info.get("data_fingerprint"), folder, fingerprint,
                         "its scores compare only with results of this same evaluator; leave --evaluator out to "
                         "train (or reuse) one on this data")
    for g in gens:
        trained_on = g.info.get("trained_on") or {}
        _warn_other_data(f"run {g.name!r}", trained_on.get("data"), trained_on.get("data_fingerprint"), folder,
                         fingerprint, "that is fine for a transfer test; for the usual protocol evaluate it on "
                         "the data it was trained on")
    ev = evaluator
    t_start = time.perf_counter()

    from t2mlab.train.dataset import TextMotionEvalDataset

    d = cfg0.data
    ev, ev_mean, ev_std, ev_norm, ev_vectors = _evaluator_space(ev, gens, folder)
    data_seed = mix_seed(seed, "test data")

    def dataset(vectors, mean, std):
        return TextMotionEvalDataset(folder, items, vectors, mean, std, unit_length=d.unit_length,
                                     max_text_len=cfg0.text.max_text_len, seed=data_seed,
                                     max_motion_length=d.max_motion_length)

    gt_ds = dataset(ev_vectors, ev_mean, ev_std)
    n_items = len(gt_ds)  # == len(items): checked against every protocol size above
    ev_sha = vectors_sha256(ev_vectors)
    run_ds = {}  # datasets with each run's own word vectors, when they differ from the evaluator's
    for g in gens:
        sha = vectors_sha256(g.vectors)
        if sha != ev_sha and sha not in run_ds:
            run_ds[sha] = dataset(g.vectors, ev_mean, ev_std)
    gen_sha = {g.name: vectors_sha256(g.vectors) for g in gens}

    rep_seeds = [mix_seed(seed, "replication", r) for r in range(R)]
    setup = _Setup(gens, ev, gt_ds, run_ds, gen_sha, ev_sha, protocols, n_items, pool, mm_n, mm_k, mm_times,
                   diversity_times, data_seed)
    weights = {g.name: J.weights_sha256(g.vae, g.decoder, g.length_estimator) for g in gens}  # what is scored
    key = None  # what a replication depends on: only needed to read or write a journal
    if journal is not None or reuse:
        key = _journal_key(setup, folder, fingerprint, weights, ev_vectors, ev_mean, ev_std, seed)
    done = {r: v for r, v in J.read_journal(journal, key).items() if r < R}
    for earlier in reuse or ():
        done.update({r: v for r, v in J.read_journal(earlier, key, quiet=True).items() if r < R and r not in done})
    reused = sorted(done)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=R, initial=len(done), desc="evaluate", unit="rep")
    todo = [(r, rs) for r, rs in enumerate(rep_seeds) if r not in done]
    for (r, _), (rows, rep_info, conv) in zip(todo, _run_replications(setup, todo, workers)):
        done[r] = J.plain({"rows": rows, "info": rep_info, "converted": conv})
        J.write_journal(journal, key, done)
        if bar is not None:
            bar.update(1)
            shown = {"real": f"{rows[GT_NAME]['top1']:.3f}"}
            if gens:
                shown["top1"] = f"{rows[gens[0].name]['top1']:.3f}"
            bar.set_postfix(**shown)
    if bar is not None:
        bar.close()
    records, reps, converted = [], [], {}
    for r in range(R):
        rows, rep_info = done[r]["rows"], done[r]["info"]
        converted.update(done[r]["converted"])
        for model in (GT_NAME, *names):  # a fixed order (a journal's JSON keeps its keys sorted)
            row = rows[model]
            train_seed = (gens[0].cfg.train.seed if gens else 0) if model == GT_NAME else next(
                g.cfg.train.seed for g in gens if g.name == model)
            for metric in METRICS:
                if metric in row:
                    records.append({"model": model, "variant": model, "seed": train_seed, "replication": r,
                                    "eval_seed": rep_seeds[r], "metric": metric, "value": float(row[metric])})
        reps.append(rep_info)
    provenance = {
        "models": {g.name: {"run": None if g.run_dir is None else str(Path(g.run_dir).resolve()),
                            "config_hash": g.config_hash, "config": to_dict(g.cfg),
                            "preset": g.cfg.preset, "length_protocol": protocols[g.name],
                            "train_seed": g.cfg.train.seed, "normalisation_converted": converted.get(g.name, False),
                            "own_word_vectors": gen_sha[g.name] != ev_sha,
                            "weights_sha256": weights[g.name], **g.info}
                   for g in gens},
        "config_hash": gens[0].config_hash if len(gens) == 1 else {g.name: g.config_hash for g in gens} or None,
        "data": str(Path(folder.root).resolve()), "data_fingerprint": fingerprint,
        "evaluator": ev.describe(), "evaluator_checksum": ev.checksum, "evaluator_normalisation": ev_norm,
        "code_revision": code_revision(),
        "seeds": {"seed": seed, "data_seed": data_seed, "replications": rep_seeds},
        "protocol": {"replications": R, "batch_size": pool, "top_k": M.TOP_K, "diversity_times": diversity_times,
                     "mm_num_samples": mm_n, "mm_num_repeats": mm_k, "mm_times": mm_times,
                     # the protocol each model was scored with (the argument, or each run's own config)
                     "length_protocol": length_protocol if length_protocol is not None or not gens else
                     (protocols[gens[0].name] if len(gens) == 1 else dict(protocols)),
                     "test_items": n_items, "workers": workers,
                     "replication_threads": REPLICATION_THREADS,
                     "interval": "mean +- 1.96 std/sqrt(R), population std"},
        "replications_resumed": reused,
        "machine": machine_info(), "seconds": time.perf_counter() - t_start,
        "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    return EvalResult(records, summarize(records), provenance, reps)


def _warn_other_data(what: str, data, fingerprint, folder: HumanML3DFolder, here: str, advice: str) -> None:
    """One warning when ``what`` (an evaluator, a run) was trained on other data than ``folder``
    holds: its data fingerprint differs from the test data's ``here``. Silent when nothing is
    recorded (an official checkpoint)."""
    if fingerprint and fingerprint != here:
        warn(f"{what} was trained on other data ({data or 'a folder'}, fingerprint {str(fingerprint)[:12]}) "
             f"than the test data {folder.root} (fingerprint {here[:12]}); {advice}")


def _journal_key(setup: _Setup, folder: HumanML3DFolder, fingerprint: str, weights: dict, ev_vectors, ev_mean, ev_std,
                 seed: int) -> dict:
    """Everything a replication's numbers depend on (``eval.journal``): what may be resumed."""
    S, machine = setup, machine_info()
    key = {
        "models": {g.name: {"config_hash": g.config_hash, "device": str(g.device), "protocol": S.protocols[g.name],
                            "weights": weights[g.name],
                            "vectors": S.gen_sha[g.name], "normalisation": J.array_sha256(g.mean, g.std)}
                   for g in S.gens},
        "evaluator": S.ev.checksum, "evaluator_vectors": S.ev_sha,
        "evaluator_normalisation": J.array_sha256(ev_mean, ev_std),
        "data": str(Path(folder.root).resolve()), "data_fingerprint": fingerprint,
        "test_items": J.text_sha256(f"{it.name} {it.start_frame} {it.end_frame}" for it in S.gt_ds.items),
        "seed": seed, "data_seed": S.data_seed,
        "sizes": {"batch_size": S.pool, "mm_num_samples": S.mm_n, "mm_num_repeats": S.mm_k,
                  "mm_times": S.mm_times, "diversity_times": S.diversity_times},
        "replication_threads": REPLICATION_THREADS, "code_revision": code_revision(),
        "machine": {k: machine[k] for k in ("cpu_model", "torch", "numpy", "float32_packing_backend")},
    }
    gpus = sorted({torch.cuda.get_device_name(g.device) for g in S.gens if g.device.type == "cuda"})
    if gpus:  # a GPU model rounds its own way; CPU-only keys stay as they were
        key["gpus"] = gpus
    return key


def journal_path(result_file) -> Path:
    """Where the finished replications of the evaluation that writes ``result_file`` are kept."""
    result_file = Path(result_file)
    return result_file.with_name(result_file.name + ".partial")


def kept_journal_path(result_file) -> Path:
    """Where ``cli_evaluate`` keeps those replications once ``result_file`` is written, so that a
    rerun (the same command, or more replications) computes only what is missing."""
    result_file = Path(result_file)
    return result_file.with_name(result_file.name + ".replications")


def _lengths_sha(m_len: np.ndarray) -> str:
    import hashlib

    return hashlib.sha256(np.asarray(m_len, dtype=np.int64).tobytes()).hexdigest()[:16]


def cli_evaluate(run, data, replications: int = 20, out=None, length_protocol: str | None = None, seed: int = 0,
                 *, evaluator=None, cache_root=None, workers: int = 1, progress: bool = True, device=None,
                 **options) -> int:
    """``python -m t2mlab evaluate RUN --data DIR [--replications R] --out RESULTS.json``.

    Prints the summary table and writes records, summary and provenance to ``out``. Finished
    replications are kept in ``out.partial`` until then, and in ``out.replications`` after:
    a killed or finished evaluation run again with the same arguments (or more replications)
    runs only the missing ones (``eval.journal``); one of another run, evaluator, data,
    protocol or code revision reuses nothing.
    ``evaluator`` (a cache folder or an official ``finest.tar``) and ``options`` (the
    protocol sizes of ``evaluate``; the CLI passes ``--batch-size``, ``--mm-num-samples`` and
    ``--diversity-times`` when given, the official constants otherwise).
    """
    if out is None or str(out) == "":
        raise T2MLabError("evaluate needs --out RESULTS.json to write the results to")
    if not str(out).endswith(".json"):
        raise T2MLabError(f"--out must name a .json file, got {out}")
    journal, kept = journal_path(out), kept_journal_path(out)
    result = evaluate(run, data, evaluator, replications=replications, length_protocol=length_protocol, seed=seed,
                      progress=progress, cache_root=cache_root, workers=workers, journal=journal, device=device,
                      reuse=[kept], **options)
    result.save(out)
    J.keep_journal(journal, kept)  # every replication of this result, for a rerun
    if result.provenance["replications_resumed"]:
        print(f"resumed: {len(result.provenance['replications_resumed'])} replication(s) reused (finished by an "
              f"earlier or killed run of this evaluation; kept in {kept})")
    print(result.table())
    if 1 < replications < 10:
        print(f"± is the paper's 1.96·std/√R (population std) over R = {replications} replications, meant for "
              "R = 20; this few replications make it too narrow (t2mlab.eval.stats.t_interval gives the "
              "Student-t interval of the records)")
    secs = result.provenance["seconds"]
    plural = "" if replications == 1 else "s"
    resumed = len(result.provenance["replications_resumed"])
    ran = f" ({replications - resumed} run now, {resumed} from the journal)" if resumed else ""
    print(f"{replications} replication{plural}{ran} in {secs:.0f} s; evaluator "
          f"{result.provenance['evaluator_checksum'][:12]}; results in {out}")
    return 0


__all__ = ["evaluate", "cli_evaluate", "journal_path", "kept_journal_path", "EvalResult", "MotionGenerator", "embed_generated", "GT_NAME", "METRICS",
           "LABELS", "DIRECTION", "LENGTH_PROTOCOLS"]
