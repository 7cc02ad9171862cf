"""``python -m t2mlab bench``: the measured speed of every stage, with same-run baselines.

Each record is the MEDIAN wall-clock seconds of one unit of work after warm-up runs (a shared
machine only adds time, so ``min_seconds`` is kept too):

    features           one 171-frame clip through ``joints_to_features`` (263-d)
    corpus             one base motion (and its mirror) of the embedded corpus (``make_item``)
    train_autoencoder  one step of stage 1 (batch 32 windows of ``autoencoder.window`` frames)
    train_length       one step of stage 2 (batch 32 captions of 22 tokens)
    train_vae          one step of stage 3 (batch 32, 49 snippets, autoregressive case)
    generate           one batch from the prior + decoder (batch 1 and 32, 49 snippets)
    evaluate           one replication of the evaluation protocol (lab, untrained weights)
    render             one 640x480 frame of the PyVista scene (raster renderer if no OpenGL)

Every training step is built from the models exactly as the trainers in ``t2mlab.train`` do
it per batch (forward, losses, ``zero_grad``, backward, per-network ``clip_grad_norm_``,
Adam) on random inputs of the real shapes -- timing does not depend on values, and no data
loading is included. The VAE step and generation come from
``vae_step_functions``, built from the trainer's own functions; their same-run baseline is ``plain_loop``, the
official per-step formulation (``baseline_seconds``; ``speedup`` = baseline / seconds).
Quoted official figures (issue 9 / the model issue: 4.2 s per VAE step and 0.97 s per
generated batch of 32 at paper size, 17.5 ms per 171-frame feature clip, all on this
project's 2-core CPU) are kept as ``official_seconds`` and ``speedup_vs_official``; they
were NOT measured in this run.

The machine record has cores, threads, the torch build (MKL, oneDNN, OpenMP, CPU
capability), the load average, and the measured float32 matrix-multiply peak
(``matmul_peak``: the fastest of ``torch.mm`` and the packed MKL / oneDNN products), against
which the VAE step's achieved GFLOP/s (FLOPs counted with
``torch.utils.flop_counter.FlopCounterMode``, forward + backward) is reported.
``compare_reports`` gives per-record ratios new/old (< 1 is faster). ``cli_bench`` journals each
record to ``BENCH.json.partial`` as it is measured, and a killed bench resumes from it.

Paper-size VAE records also time the opt-in bf16 autocast variant
(``train.precision=bf16``, ``models.precision.precision_context``: bf16 matmuls, float32 weights and
element-wise maths; it changes numerics and is never the default) as ``bf16_seconds``, and
the float32 loop with weight packing turned off (``models.packed.weight_packing(False)``) as
``unpacked_seconds`` (``packing_speedup`` = unpacked / packed, same run).
All variants of one unit of work are called in turn (fn, baseline, bf16, fn, ...) so that
their ratios see the same load; ``cpu_seconds`` (process CPU time) is recorded beside the
wall time because on a shared machine it moves much less.

Duration, measured with ``--threads 1`` on the project's 2-core machine at load average ~7
(shared with other jobs): ``--quick`` 150-190 s (104 s with 1 thread and 68 s with 2 on the
quiet machine); the full bench 563 s, of which 110 s is the
one-off generation of the default 3000-motion corpus for ``evaluate`` (cached afterwards).
On an oversubscribed machine use ``--threads 1``: there, 2 threads were 3-30x SLOWER than 1.
"""

from __future__ import annotations

import json
import os
import statistics
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from t2mlab.errors import T2MLabError
from t2mlab.train.loop import optimisation_step

#: record names in table order
NAMES = ("features", "corpus", "train_autoencoder", "train_length", "train_vae", "generate",
         "evaluate", "render")
#: quoted figures of the official implementation (NOT measured here), keyed (name, preset, batch)
OFFICIAL_SECONDS = {("features", None, 1): 17.5e-3, ("train_vae", "paper", 32): 4.2,
                    ("generate", "paper", 32): 0.97}
BATCH = 32  # every training-step record: batch 32 (issue 9)
SNIPPETS = 49  # the VAE's full curriculum length (196 frames)
CAPTION_LEN = 22  # max_text_len 20 + sos/eos
SCHEMA = "t2mlab-bench/1"


# ----------------------------------------------------------------------------- timing


class Times(list):
    """Wall seconds of each timed call (a list), with the process CPU seconds in ``cpu``.

    CPU seconds are what the process itself computed: on a machine shared with other jobs
    they move much less than wall time (with one thread they are nearly load-independent;
    with several, OpenMP spin-waiting is counted too).
    """

    def __init__(self):
        super().__init__()
        self.cpu: list[float] = []

    def call(self, fn: Callable[[], object]) -> None:
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        self.append(time.perf_counter() - t0)
        self.cpu.append(time.process_time() - c0)


def time_calls(fn: Callable[[], object], repeats: int = 3, warmup: int = 1) -> Times:
    """Wall (and CPU) seconds of ``repeats`` calls of ``fn`` after ``warmup`` untimed calls."""
    if repeats < 1 or warmup < 0:
        raise T2MLabError(f"repeats must be >= 1 and warmup >= 0, got {repeats} and {warmup}; fix the bench settings.")
    for _ in range(warmup):
        fn()
    times = Times()
    for _ in range(repeats):
        times.call(fn)
    return times


def time_alternating(fns: list[Callable[[], object]], repeats: int = 3, warmup: int = 1) -> list[Times]:
    """Times of several variants of one unit of work, called in turn (a, b, c, a, b, c...).

    Alternating puts every variant under the same load drift on a shared machine, so their
    ratios are fairer than those of back-to-back series.
    """
    if repeats < 1 or warmup < 0:
        raise T2MLabError(f"repeats must be >= 1 and warmup >= 0, got {repeats} and {warmup}; fix the bench settings.")
    for _ in range(warmup):
        for f in fns:
            f()
    out = [Times() for _ in fns]
    for _ in range(repeats):
        for f, times in zip(fns, out):
            times.call(f)
    return out


def _record(name: str, preset: str | None, batch: int, times: list[float], **extra) -> dict:
    rec = {"name": name, "preset": preset, "batch": int(batch), "seconds": float(statistics.median(times)),
           "min_seconds": float(min(times)), "repeats": len(times)}
    if getattr(times, "cpu", None):
        rec["cpu_seconds"] = float(statistics.median(times.cpu))
    rec.update(extra)
    official = OFFICIAL_SECONDS.get((name, preset, batch))
    if official is not None:
        rec["official_seconds"] = official
        rec["speedup_vs_official"] = official / rec["seconds"]
    return rec


def _with_baseline(rec: dict, base_times: list[float], what: str) -> dict:
    rec["baseline"] = what
    rec["baseline_seconds"] = float(statistics.median(base_times))
    rec["baseline_min_seconds"] = float(min(base_times))
    rec["speedup"] = rec["baseline_seconds"] / rec["seconds"]
    if getattr(base_times, "cpu", None) and rec.get("cpu_seconds"):
        rec["baseline_cpu_seconds"] = float(statistics.median(base_times.cpu))
        rec["cpu_speedup"] = rec["baseline_cpu_seconds"] / rec["cpu_seconds"]
    return rec


# ----------------------------------------------------------------------------- FLOPs and peak


def matmul_flops(m: int, k: int, n: int) -> int:
    """FLOPs of an (m, k) @ (k, n) matrix product: one multiply and one add per term."""
    return 2 * int(m) * int(k) * int(n)


def gflops(flops: float, seconds: float) -> float:
    """Achieved GFLOP/s of ``flops`` floating-point operations done in ``seconds``."""
    if seconds <= 0:
        raise T2MLabError(f"seconds must be positive to compute GFLOP/s, got {seconds}.")
    return float(flops) / seconds / 1e9


def matmul_peak(n: int = 2048, repeats: int = 5, dtype: torch.dtype = torch.float32) -> dict:
    """The machine's measured matrix-multiply rate: best of ``repeats`` (n, n) @ (n, n) products
    on each GEMM library the loop can use, the fastest one counting as the peak.

    ``torch.mm`` (MKL in x86 builds) and, where this torch build has them, the packed
    products of ``models.packed`` (MKL's and oneDNN's, weight packed once for n rows). One
    library alone would flatter the fraction of peak on some CPUs: on the AMD EPYC this
    project ran on, oneDNN multiplied 1.2-1.5x faster than MKL (2048², two threads).
    ``by_backend`` keeps each rate, ``backend`` names the fastest (``_peak_of``). Uses the current ``torch.get_num_threads()`` threads;
    the best time is the least disturbed (``run_bench`` measures it at the start and at the
    end and keeps the better).
    """
    from t2mlab.models import packed

    g = torch.Generator().manual_seed(0)
    a = torch.randn(n, n, generator=g).to(dtype)
    b = torch.randn(n, n, generator=g).to(dtype)
    out = torch.empty(n, n, dtype=dtype)
    calls = {"mm": lambda: torch.mm(a, b, out=out)}
    bt = b.t().contiguous()  # packed products compute x @ W^T, so W = b^T gives a @ b
    for kind in packed.BACKENDS:
        if (dtype == torch.float32 or kind == "onednn") and packed.packing_available(dtype, kind):
            w = packed._pack(bt, n, kind)
            calls[kind] = lambda w=w, kind=kind: packed._packed_linear(a, w, bt, n, kind)
    flops = matmul_flops(n, n, n)
    by_backend = {}
    for name, call in calls.items():
        times = time_calls(call, repeats=repeats, warmup=1)
        by_backend[name] = {"seconds": min(times), "gflops": gflops(flops, min(times)),
                            # per CPU-second of all threads: the per-core rate, much less disturbed by load
                            "gflops_per_cpu_second": gflops(flops, max(min(times.cpu), 1e-9))}
    return _peak_of(by_backend, n=n, dtype=str(dtype).replace("torch.", ""), threads=torch.get_num_threads())


def _peak_of(by_backend: dict, **meta) -> dict:
    """The peak record of per-library rates: the fastest library's, with the best per-CPU-second rate."""
    best = max(by_backend, key=lambda k: by_backend[k]["gflops"])
    return {**meta, "backend": best, **by_backend[best],
            "gflops_per_cpu_second": max(r["gflops_per_cpu_second"] for r in by_backend.values()),
            "by_backend": by_backend}


def _best_of_peaks(a: dict, b: dict) -> dict:
    """Two ``matmul_peak`` records merged library by library (on a shared machine the faster
    measurement is the less disturbed one)."""
    merged = {}
    for name in {**a["by_backend"], **b["by_backend"]}:
        runs = [p["by_backend"][name] for p in (a, b) if name in p["by_backend"]]
        fast = max(runs, key=lambda r: r["gflops"])
        merged[name] = {**fast, "gflops_per_cpu_second": max(r["gflops_per_cpu_second"] for r in runs)}
    return _peak_of(merged, **{k: a[k] for k in ("n", "dtype", "threads")})


def count_flops(fn: Callable[[], object]) -> int:
    """Total FLOPs (matmuls, convolutions, forward and backward) of one call of ``fn``.

    Counted with weight packing off: the counter knows aten's matmuls, not the packed MKL /
    oneDNN operators, which do the same products (``models.packed``).
    """
    from torch.utils.flop_counter import FlopCounterMode

    from t2mlab.models.packed import weight_packing

    with weight_packing(False), FlopCounterMode(display=False) as counter:
        fn()
    return int(counter.get_total_flops())


# ----------------------------------------------------------------------------- machine


def machine() -> dict:
    """Cores, threads, torch build and current load of this machine (``provenance.machine_info`` +)."""
    from t2mlab.provenance import machine_info

    info = machine_info()
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    info.update({
        "cores_available": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "torch_interop_threads": torch.get_num_interop_threads(),
        "omp_num_threads_env": os.environ.get("OMP_NUM_THREADS"),
        "mkl": torch.backends.mkl.is_available(),
        "onednn": torch.backends.mkldnn.is_available(),
        "openmp": torch.backends.openmp.is_available(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "load_average": load,
    })
    return info


# ----------------------------------------------------------------------------- stages


def _fixture_clip() -> tuple[np.ndarray, str]:
    """The 171-frame fixture clip (joints), or a 171-frame clip of the embedded generator."""
    root = Path(__file__).resolve().parents[1]
    path = root.parent / "shared" / "fixtures" / "humanml3d" / "process_input_012314.npy"
    if path.is_file():
        return np.load(path, allow_pickle=False), "fixture process_input_012314.npy"
    from t2mlab.data.synthetic.corpus import make_item

    for index in range(200):  # the first generated motion with at least 171 frames, cut to 171
        joints = make_item(index, 0).joints
        if len(joints) >= 171:
            return np.asarray(joints[:171], dtype=np.float64), f"embedded corpus motion {index:06d} (fixture absent)"
    raise T2MLabError("no 171-frame clip found for the features bench; restore ../shared/fixtures/humanml3d.")


def bench_features(repeats: int, warmup: int) -> dict:
    """One 171-frame clip -> (170, 263) features; baseline: the quoted official 17.5 ms."""
    from t2mlab.representation import joints_to_features

    clip, source = _fixture_clip()
    times = time_calls(lambda: joints_to_features(clip), repeats=repeats, warmup=warmup)
    return _record("features", None, 1, times, frames=int(len(clip)), source=source,
                   note="official figure quoted, not measured in this run")


def bench_corpus(repeats: int, warmup: int) -> dict:
    """One base motion of the embedded corpus (synthesis, captions, features of it and its mirror)."""
    from t2mlab.data.synthetic.corpus import make_item

    counter = iter(range(10**6))  # a new motion per call: lengths and primitives vary
    times = time_calls(lambda: make_item(next(counter), 0), repeats=repeats, warmup=warmup)
    return _record("corpus", None, 1, times, seed=0)


def autoencoder_step(cfg, batch_size: int = BATCH, seed: int = 0) -> Callable[[], None]:
    """Stage 1's step (``train.autoencoder``): Eq. 2 on a batch of windows, backward, Adam x2."""
    from t2mlab.models import autoencoder_loss, build_movement_autoencoder, drop_contacts

    torch.manual_seed(seed)
    a = cfg.autoencoder
    enc, dec = build_movement_autoencoder(cfg)
    enc.train()
    dec.train()
    opts = {"movement_encoder": torch.optim.Adam(enc.parameters(), lr=a.lr),
            "movement_decoder": torch.optim.Adam(dec.parameters(), lr=a.lr)}
    motion = torch.randn(batch_size, a.window, cfg.data.dim_pose, generator=torch.Generator().manual_seed(seed))  # (B, W, D)

    def step():
        codes = enc(drop_contacts(motion))  # (B, W/4, C)
        out = autoencoder_loss(dec(codes), motion, codes, a.lambda_sparsity, a.lambda_smooth)
        optimisation_step(out["loss"], opts)

    return step


def length_step(cfg, batch_size: int = BATCH, seed: int = 0) -> Callable[[], None]:
    """Stage 2's step (``train.length``): cross entropy over the bins, backward, clip, Adam."""
    import torch.nn.functional as F

    from t2mlab.models import build_length_estimator

    torch.manual_seed(seed)
    c = cfg.length
    g = torch.Generator().manual_seed(seed)
    est = build_length_estimator(cfg)
    est.train()
    opts = {"estimator": torch.optim.Adam(est.parameters(), lr=c.lr)}
    L = CAPTION_LEN
    word_emb = torch.randn(batch_size, L, cfg.text.word_dim, generator=g)  # (B, L, E)
    pos = torch.zeros(batch_size, L, cfg.text.pos_dim)  # (B, L, P)
    pos[..., 0] = 1
    cap_len = torch.randint(L // 2, L + 1, (batch_size,), generator=g)
    cap_len[0] = L
    target = torch.randint(0, c.n_bins, (batch_size,), generator=g)

    def step():
        loss = F.cross_entropy(est(word_emb, pos, cap_len), target)
        optimisation_step(loss, opts, {"estimator": est}, c.clip)

    return step


def vae_step_functions(cfg, batch_size: int = BATCH, steps: int = SNIPPETS, caption_len: int = CAPTION_LEN,
                       teacher_force: bool = False, seed: int = 0, plain: bool = False,
                       precision: str = "float32"):
    """``(train_step, generate)``: zero-argument callables doing one unit of work each.

    ``train_step`` is one optimisation step of the VAE stage, through the trainer's own functions
    (``train.vae.vae_optimisers``, ``vae_batch_losses``, ``train.loop.optimisation_step``: frozen
    encoder, VAE pass, decoder, Eq. 6, backward, per-network clip, Adam); ``generate`` is one
    batch of ``vae.generate`` from the prior plus the movement decoder, in inference mode.
    ``plain=True`` uses ``TemporalVAE.plain_loop`` (the official per-step formulation: the
    same-run baseline). ``precision`` stands for ``train.precision`` ("bf16": the opt-in autocast).
    The modules are in train mode for ``train_step`` and eval mode for ``generate``.

    Shapes: the random inputs are word_emb (B, L, E), motion (B, 4S, D), m_lens (B,) = 4S.
    """
    from dataclasses import replace

    from t2mlab.config import validate
    from t2mlab.models import build_movement_autoencoder, build_temporal_vae, start_code
    from t2mlab.models.precision import precision_context
    from t2mlab.train.vae import vae_batch_losses, vae_optimisers

    cfg = replace(cfg, train=replace(cfg.train, precision=precision))
    validate(cfg)  # an unknown precision is refused before anything is built
    torch.manual_seed(seed)
    g = torch.Generator().manual_seed(seed)
    B, S, L = batch_size, steps, caption_len
    D, E, P = cfg.data.dim_pose, cfg.text.word_dim, cfg.text.pos_dim
    vae = build_temporal_vae(cfg)
    unit = vae.unit
    motion = torch.randn(B, unit * S, D, generator=g)  # (B, 4S, D)
    word_emb = torch.randn(B, L, E, generator=g)  # (B, L, E)
    pos = torch.zeros(B, L, P)  # (B, L, P)
    pos[..., 0] = 1
    cap_len = torch.randint(max(1, L // 2), L + 1, (B,), generator=g)
    cap_len[0] = L
    m_lens = torch.full((B,), unit * S)
    enc = dec = None
    if cfg.vae.snippets:
        enc, dec = build_movement_autoencoder(cfg)
        enc.eval()
        for p in enc.parameters():
            p.requires_grad_(False)  # frozen, as in the trainer
        vae.set_start_code(start_code(enc))
    nets, opts = vae_optimisers(vae, dec, cfg)

    def train_step():
        vae.train()
        if dec is not None:
            dec.train()
        losses = vae_batch_losses(vae, enc, dec, word_emb, pos, cap_len, motion, m_lens, teacher_force=teacher_force,
                                  generator=g, cfg=cfg, plain=plain)
        optimisation_step(losses["loss"], opts, nets, cfg.vae.clip)

    def generate():
        vae.eval()
        if dec is not None:
            dec.eval()
        with torch.inference_mode(), precision_context(precision):
            if plain:
                out = vae.plain_loop(word_emb, pos, cap_len, m_lens, generator=g)
            else:
                out = vae.generate(word_emb, pos, cap_len, m_lens, generator=g)
            if dec is not None:
                dec(out.codes)  # (B, 4S, D)

    return train_step, generate


_PLAIN = "plain_loop (official per-step formulation), interleaved"


def _without_packing(fn: Callable[[], object]) -> Callable[[], None]:
    from t2mlab.models.packed import weight_packing

    def run() -> None:
        with weight_packing(False):
            fn()

    return run


def _vae_variants(cfg, batch: int, which: int, baseline: bool, bf16: bool, unpacked: bool = False):
    """The float32 unit of work (``which`` 0 = train step, 1 = generate) and its variants.

    ``unpacked`` runs the same float32 callable (same modules) with weight packing off.
    """
    fns = {"float32": vae_step_functions(cfg, batch, SNIPPETS, CAPTION_LEN)[which]}
    if unpacked:
        fns["unpacked"] = _without_packing(fns["float32"])
    if baseline:
        fns["plain"] = vae_step_functions(cfg, batch, SNIPPETS, CAPTION_LEN, plain=True)[which]
    if bf16:
        fns["bf16"] = vae_step_functions(cfg, batch, SNIPPETS, CAPTION_LEN, precision="bf16")[which]
    return fns


def _add_variants(rec: dict, times: dict) -> dict:
    if "plain" in times:
        _with_baseline(rec, times["plain"], _PLAIN)
    if "unpacked" in times:
        rec["unpacked_seconds"] = float(statistics.median(times["unpacked"]))
        rec["packing_speedup"] = rec["unpacked_seconds"] / rec["seconds"]  # same run
    if "bf16" in times:
        t = times["bf16"]
        rec["bf16_seconds"] = float(statistics.median(t))
        rec["bf16_speedup"] = rec["seconds"] / rec["bf16_seconds"]  # over float32, same run
        if t.cpu and rec.get("cpu_seconds"):
            rec["bf16_cpu_seconds"] = float(statistics.median(t.cpu))
            rec["bf16_cpu_speedup"] = rec["cpu_seconds"] / rec["bf16_cpu_seconds"]
        if "baseline_seconds" in rec:
            rec["bf16_speedup_vs_baseline"] = rec["baseline_seconds"] / rec["bf16_seconds"]
        if "official_seconds" in rec:
            rec["bf16_speedup_vs_official"] = rec["official_seconds"] / rec["bf16_seconds"]
    return rec


def bench_train_vae(cfg, name: str, repeats: int, warmup: int, baseline: bool, flops: bool,
                    peak: dict | None, bf16: bool = False, unpacked: bool = False) -> dict:
    """One VAE training step (float32), with the plain-loop baseline and the opt-in bf16 and
    unpacked variants."""
    fns = _vae_variants(cfg, BATCH, 0, baseline, bf16, unpacked)
    times = dict(zip(fns, time_alternating(list(fns.values()), repeats, warmup)))
    rec = _record("train_vae", name, BATCH, times["float32"], snippets=SNIPPETS, teacher_force=False)
    _add_variants(rec, times)
    if flops:
        rec["flops"] = count_flops(fns["float32"])
        rec["gflops"] = gflops(rec["flops"], rec["min_seconds"])
        rec["gflops_per_cpu_second"] = gflops(rec["flops"], max(min(times["float32"].cpu), 1e-9))
        if peak:
            rec["fraction_of_peak"] = rec["gflops"] / peak["gflops"]
            rec["cpu_fraction_of_peak"] = rec["gflops_per_cpu_second"] / peak["gflops_per_cpu_second"]
    return rec


def bench_generate(cfg, name: str, batch: int, repeats: int, warmup: int, baseline: bool,
                   bf16: bool = False, unpacked: bool = False) -> dict:
    """One generated batch (text encoder, VAE loop from the prior, decoder; inference mode)."""
    fns = _vae_variants(cfg, batch, 1, baseline, bf16, unpacked)
    times = dict(zip(fns, time_alternating(list(fns.values()), repeats, warmup)))
    rec = _record("generate", name, batch, times["float32"], snippets=SNIPPETS,
                  includes="text encoder, VAE loop from the prior, movement decoder; inference mode")
    return _add_variants(rec, times)


def _untrained_generator_and_evaluator(cfg, folder):
    """A ``MotionGenerator`` and an ``EvaluatorHandle`` with untrained weights at ``cfg`` sizes.

    Timing does not depend on the weights, so the bench needs no trained run.
    """
    from t2mlab.eval.evaluator import EvaluatorHandle, evaluator_vectors
    from t2mlab.generate import MotionGenerator
    from t2mlab.models import (build_evaluator, build_length_estimator, build_movement_autoencoder,
                               build_temporal_vae, start_code)
    from t2mlab.train.dataset import run_mean_std

    torch.manual_seed(0)
    vectors = evaluator_vectors(folder, cfg)
    mean, std = run_mean_std(folder, cfg)
    enc, dec = build_movement_autoencoder(cfg)
    vae = build_temporal_vae(cfg)
    vae.set_start_code(start_code(enc.eval()))
    est = build_length_estimator(cfg)
    for m in (vae, dec, est):
        m.eval()
    gen = MotionGenerator("bench", cfg, vae, dec, est, vectors, mean, std)
    text, motion = build_evaluator(cfg)
    ev_enc, _ = build_movement_autoencoder(cfg)
    ev = EvaluatorHandle(text, motion, ev_enc, checksum="untrained-bench", source="bench",
                         vectors=vectors, mean=mean, std=std, unit_length=cfg.data.unit_length,
                         max_motion_length=cfg.data.max_motion_length)
    return gen, ev


def bench_evaluate(motions: int | None, repeats: int, mm_num_samples: int = 100, mm_num_repeats: int = 30,
                   diversity_times: int = 300) -> dict:
    """One replication of the protocol at lab size on the embedded corpus (``motions`` base motions).

    The seconds are the protocol's own per-replication time (ground-truth passes, generation
    pass with estimated lengths, MultiModality set, metrics), not the one-off set-up
    (datasets, fingerprint); each timed replication is a separate ``evaluate(replications=1)``
    call with its own seed.
    """
    from t2mlab.config import preset
    from t2mlab.data.humanml3d import HumanML3DFolder
    from t2mlab.eval.protocol import evaluate
    from t2mlab.paths import embedded_corpus

    cfg = preset("lab")
    t0 = time.perf_counter()
    folder = HumanML3DFolder(embedded_corpus(motions))
    corpus_s = time.perf_counter() - t0
    gen, ev = _untrained_generator_and_evaluator(cfg, folder)
    times, info = [], {}
    for r in range(repeats + 1):  # the first is the warm-up
        res = evaluate(gen, folder, ev, replications=1, seed=r, progress=False, mm_num_samples=mm_num_samples,
                       mm_num_repeats=mm_num_repeats, diversity_times=diversity_times)
        if r > 0:
            times.append(float(res.replications[0]["seconds"]))
        info = res.provenance["protocol"]
    return _record("evaluate", "lab", info.get("batch_size", 32), times, corpus_motions=motions,
                   test_items=info.get("test_items"), mm_num_samples=mm_num_samples,
                   mm_num_repeats=mm_num_repeats, diversity_times=diversity_times, corpus_ready_seconds=corpus_s,
                   note="untrained lab-size weights; estimated lengths; one process")


def bench_render(frames: int, warmup: int) -> dict:
    """Seconds per 640x480 frame of one ``SkeletonScene`` (one plotter reused for all frames)."""
    joints, _ = _fixture_clip()  # (T, J, 3) joint positions, y up
    try:
        from t2mlab.viz.render3d import SkeletonScene, opengl_status

        ok, why = opengl_status()
    except ImportError as err:  # pyvista missing
        ok, why = False, str(err)
    if ok:
        with SkeletonScene([joints], ["a person serves a tennis ball"], window_size=(640, 480)) as scene:
            idx = iter(range(10**6))
            times = time_calls(lambda: (scene.show_frame(next(idx) % scene.num_frames), scene.screenshot()),
                               repeats=frames, warmup=warmup)
        return _record("render", None, 1, times, renderer="pyvista", window=[640, 480])
    from t2mlab.viz.raster import render_frames_raster

    idx = iter(range(10**6))
    times = time_calls(lambda: render_frames_raster(joints, size=(480, 640), frames=[next(idx) % len(joints)]),
                       repeats=frames, warmup=warmup)
    return _record("render", None, 1, times, renderer="raster", window=[640, 480], note=f"no OpenGL: {why}")


# ----------------------------------------------------------------------------- the run


@dataclass(frozen=True)
class BenchPlan:
    """What one bench run measures and how often (``quick_plan`` / ``full_plan``)."""

    names: tuple[str, ...] = NAMES
    presets: tuple[str, ...] = ("smoke", "lab", "paper")
    generate_presets: tuple[str, ...] = ("lab", "paper")
    generate_batches: tuple[int, ...] = (1, 32)
    repeats: int = 5
    warmup: int = 1
    heavy_repeats: int = 3  # paper-size VAE steps and their baselines
    cheap_repeats: int = 20  # features, corpus, render frames
    baselines: bool = True
    flops: bool = True
    bf16: bool = True  # the opt-in bf16 variant of the paper-size VAE records
    unpacked: bool = True  # the paper-size float32 VAE records also without weight packing
    threads: int | None = None  # torch.set_num_threads for the run; None = leave as is
    eval_motions: int | None = None  # None = the default embedded corpus (3000 motions)
    eval_repeats: int = 2
    eval_mm: tuple[int, int, int] = (100, 30, 300)  # mm_num_samples, mm_num_repeats, diversity_times
    quick: bool = False


def quick_plan() -> BenchPlan:
    """Fewer repeats; ``evaluate`` on a 400-motion corpus with smaller MultiModality/Diversity sets.

    150-190 s measured on the shared 2-core machine (load ~7, 1 thread); less when idle.
    The opt-in bf16 variant is timed only on a CPU with bf16 matrix units: emulated, one
    paper-size bf16 step took 154 s on the AVX2-only AMD EPYC (8.4 s in float32), which made
    the quick bench 695 s there. The full bench always times it.
    """
    from t2mlab.models.precision import bf16_units

    return BenchPlan(repeats=3, warmup=1, heavy_repeats=2, cheap_repeats=7, eval_motions=400, eval_repeats=1,
                     eval_mm=(30, 12, 60), quick=True, bf16=bool(bf16_units()))


def full_plan() -> BenchPlan:
    return BenchPlan()


def _read_journal(path: Path | None, identity: dict, say: Callable[[str], None]) -> tuple[list[dict], dict | None]:
    """The records (and first matmul peak) a killed bench left in ``path``, if it measured the same
    plan with the same code on the same machine setup; else none (the file is then overwritten)."""
    if path is None or not path.is_file():
        return [], None
    try:
        old = json.loads(path.read_text())
        same = old.get("identity") == identity and all(_is_bench_record(r) for r in old["records"])
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        same = False
    if not same:
        say(f"{path} holds a killed bench of another plan, code revision or machine setup (or is damaged); "
            "measuring everything again")
        return [], None
    say(f"resuming the killed bench of {path}: {len(old['records'])} records kept, the rest measured now")
    return list(old["records"]), old.get("matmul_peak")


def run_bench(plan: BenchPlan | None = None, *, log: Callable[[str], None] | None = print,
              journal: str | os.PathLike | None = None) -> dict:
    """Measure every record of ``plan``; returns the BENCH.json object (``records`` + ``machine``).

    With ``journal`` (a file path), each record is written there as soon as it is measured, and a
    bench that was killed resumes from it: its records are kept (in plan order, and only when
    the plan, the code revision and the machine record -- CPU, thread count, torch build -- are
    the same) and only the rest are measured. Each record's ratios are against baselines timed
    beside it, so kept records stay valid; the report lists them under ``resumed``.
    """
    plan = plan or full_plan()
    unknown = [n for n in plan.names if n not in NAMES]
    if unknown:
        raise T2MLabError(f"unknown bench records {unknown}; choose from {', '.join(NAMES)}.")
    from t2mlab.config import PRESETS, preset

    bad = [p for p in plan.presets + plan.generate_presets if p not in PRESETS]
    if bad:
        raise T2MLabError(f"unknown presets {bad} in the bench plan; choose from {', '.join(PRESETS)}.")
    say = log or (lambda _msg: None)
    if plan.threads is not None:
        if plan.threads < 1:
            raise T2MLabError(f"threads must be at least 1, got {plan.threads}; pass --threads 1 or more.")
        torch.set_num_threads(int(plan.threads))
    from t2mlab.io import write_json
    from t2mlab.provenance import code_revision, machine_info

    t_start = time.perf_counter()
    journal = Path(journal) if journal is not None else None
    # as JSON would give it back (tuples become lists), so that a journal's identity compares equal
    identity = json.loads(json.dumps({"plan": asdict(plan), "code_revision": code_revision(),
                                      "machine": machine_info()}))
    kept, kept_peak = _read_journal(journal, identity, say)
    info = machine()
    peak = matmul_peak(repeats=3 if plan.quick else 5)
    if kept_peak is not None:
        peak = _best_of_peaks(kept_peak, peak)
    info["matmul_peak"] = peak
    say(f"matmul peak: {peak['gflops']:.1f} GFLOP/s float32 ({peak['backend']}, {peak['threads']} threads; "
        + ", ".join(f"{k} {v['gflops']:.1f}" for k, v in peak["by_backend"].items()) + "); "
        f"load average {info['load_average']}")
    if plan.quick and not plan.bf16:
        say("opt-in bf16 not timed: this CPU has no bf16 matrix units, so bf16 runs emulated and "
            "very slowly (the full bench, without --quick, times it anyway)")
    records: list[dict] = []
    resumed: list[int] = []

    def add(name: str, measure: Callable[[], dict]) -> None:
        """The next record of the plan: kept from the journal when it holds it, else measured."""
        i = len(records)
        if i < len(kept) and kept[i]["name"] == name:
            records.append(kept[i])
            resumed.append(i)
            say(format_record(kept[i]) + "   (kept from the killed bench)")
            return
        records.append(measure())
        say(format_record(records[-1]))
        if journal is not None:  # atomic: a kill while writing leaves the previous journal
            write_json(journal, {"identity": identity, "records": records, "matmul_peak": peak})

    r, w = plan.repeats, plan.warmup
    if "features" in plan.names:
        add("features", lambda: bench_features(plan.cheap_repeats, w + 1))
    if "corpus" in plan.names:
        add("corpus", lambda: bench_corpus(plan.cheap_repeats, w))
    for name in plan.presets:
        cfg = preset(name)
        heavy = name == "paper"
        rr = plan.heavy_repeats if heavy else r
        if "train_autoencoder" in plan.names:
            add("train_autoencoder", lambda: _record("train_autoencoder", name, BATCH,
                                                     time_calls(autoencoder_step(cfg), rr, w),
                                                     window=cfg.autoencoder.window))
        if "train_length" in plan.names:
            add("train_length", lambda: _record("train_length", name, BATCH, time_calls(length_step(cfg), rr, w),
                                                caption_len=CAPTION_LEN))
        if "train_vae" in plan.names:
            add("train_vae", lambda: bench_train_vae(cfg, name, rr, w, plan.baselines, plan.flops, peak,
                                                     plan.bf16 and heavy, plan.unpacked and heavy))
    if "generate" in plan.names:
        for name in plan.generate_presets:
            cfg = preset(name)
            for b in plan.generate_batches:
                rr = plan.heavy_repeats if (name == "paper" and b > 1) else r
                paper = name == "paper"
                add("generate", lambda: bench_generate(cfg, name, b, rr, w, plan.baselines, plan.bf16 and paper,
                                                       plan.unpacked and paper))
    if "evaluate" in plan.names:
        add("evaluate", lambda: bench_evaluate(plan.eval_motions, plan.eval_repeats, *plan.eval_mm))
    if "render" in plan.names:
        add("render", lambda: bench_render(plan.cheap_repeats, w + 1))
    # the peak again at the end: on a shared machine the better of the two is the less disturbed
    peak = info["matmul_peak"] = _best_of_peaks(peak, matmul_peak(repeats=3 if plan.quick else 5))
    for rec in records:
        if "gflops" in rec:
            rec["fraction_of_peak"] = rec["gflops"] / peak["gflops"]
            rec["cpu_fraction_of_peak"] = rec["gflops_per_cpu_second"] / peak["gflops_per_cpu_second"]
    try:
        info["load_average_end"] = list(os.getloadavg())
    except OSError:
        pass
    report = {"schema": SCHEMA, "quick": plan.quick, "records": records, "machine": info,
              "code_revision": identity["code_revision"], "plan": asdict(plan),
              "total_seconds": time.perf_counter() - t_start, "written": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    if resumed:  # total_seconds is then this process's share only
        report["resumed"] = {"records": resumed, "journal": str(journal)}
    return report


# ----------------------------------------------------------------------------- tables


def _key(rec: dict) -> tuple:
    return rec["name"], rec.get("preset"), int(rec.get("batch", 1))


def _is_bench_record(rec) -> bool:
    """Whether ``rec`` has what ``_key`` and the ratios read: a str name, numeric seconds, a str
    or null preset, and (when present) a whole-number batch and numeric baseline_seconds."""
    def number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    return (isinstance(rec, dict) and isinstance(rec.get("name"), str) and number(rec.get("seconds"))
            and (rec.get("preset") is None or isinstance(rec["preset"], str))
            and number(rec.get("batch", 1)) and float(rec.get("batch", 1)).is_integer()
            and (rec.get("baseline_seconds") is None or number(rec["baseline_seconds"])))


def _check_report(report, what: str) -> None:
    """Refuse, naming ``what``, anything but a bench report: a dict whose ``records`` all pass
    ``_is_bench_record``."""
    fix = "pass a BENCH.json written by `python -m t2mlab bench`."
    if not isinstance(report, dict) or not isinstance(report.get("records"), list):
        raise T2MLabError(f"{what} is not a bench report (no 'records' list); {fix}")
    if not all(_is_bench_record(r) for r in report["records"]):
        raise T2MLabError(f"{what} is not a bench report (its records have no name/seconds); {fix}")


def _fmt_s(s: float | None) -> str:
    if s is None:
        return "-"
    return f"{s * 1e3:.2f} ms" if s < 1 else f"{s:.2f} s"


def format_record(rec: dict) -> str:
    """One table row: name, preset, batch, median, and the speedups when present."""
    parts = [f"{rec['name']:<18}{rec.get('preset') or '-':<7}{rec['batch']:>4}  {_fmt_s(rec['seconds']):>11}"]
    if "baseline_seconds" in rec:
        cpu = f", cpu x{rec['cpu_speedup']:.2f}" if "cpu_speedup" in rec else ""
        parts.append(f"plain {_fmt_s(rec['baseline_seconds'])} (x{rec['speedup']:.2f}{cpu})")
    if "official_seconds" in rec:
        parts.append(f"vs quoted official {_fmt_s(rec['official_seconds'])}: x{rec['speedup_vs_official']:.2f}")
    if "gflops" in rec:
        frac = f", {100 * rec['fraction_of_peak']:.0f}% of peak" if "fraction_of_peak" in rec else ""
        if "cpu_fraction_of_peak" in rec:
            frac += f"; {100 * rec['cpu_fraction_of_peak']:.0f}% per CPU-second"
        parts.append(f"{rec['flops'] / 1e9:.0f} GFLOP at {rec['gflops']:.1f} GFLOP/s{frac}")
    if "unpacked_seconds" in rec:
        parts.append(f"[unpacked {_fmt_s(rec['unpacked_seconds'])}: packing x{rec['packing_speedup']:.2f}]")
    if "bf16_seconds" in rec:
        vs = f", x{rec['bf16_speedup_vs_official']:.2f} vs official" if "bf16_speedup_vs_official" in rec else ""
        parts.append(f"[opt-in bf16 {_fmt_s(rec['bf16_seconds'])}: x{rec['bf16_speedup']:.2f} over float32{vs}]")
    if rec.get("renderer"):
        parts.append(rec["renderer"])
    return "  ".join(parts)


def format_table(report: dict) -> str:
    """The whole report as a text table (one record per row, the machine on top)."""
    m = report.get("machine", {})
    peak = m.get("matmul_peak", {})
    head = [f"machine: {m.get('cpu_model', '?')}, {m.get('cores_available', '?')} cores, "
            f"{m.get('torch_threads', '?')} threads, torch {m.get('torch', '?')} "
            f"(MKL {m.get('mkl')}, oneDNN {m.get('onednn')}, {m.get('cpu_capability')}), "
            f"load {m.get('load_average')}",
            f"float32 packed GEMM: {m.get('float32_packing_backend', '?')}; bf16 matrix units: "
            f"{', '.join(m.get('bf16_units') or []) or 'none (bf16 is emulated, slow)'}",
            f"matmul peak {peak.get('gflops', float('nan')):.1f} GFLOP/s float32 wall "
            f"({peak.get('gflops_per_cpu_second', float('nan')):.1f} per CPU-second; "
            + (", ".join(f"{k} {v['gflops']:.1f}" for k, v in peak["by_backend"].items())
               if peak.get("by_backend") else "torch.mm only") + ")",
            f"{'record':<18}{'preset':<7}{'B':>4}  {'median':>11}"]
    load, cores, threads = m.get("load_average"), m.get("cores_available"), m.get("torch_threads")
    if load and cores and threads and load[0] > cores and threads > 1:
        # measured here: at load ~7 on 2 cores, 2 threads were 3-30x slower than 1 (OpenMP
        # barriers wait for a descheduled thread)
        head.append(f"warning: load {load[0]:.1f} on {cores} cores with {threads} threads; "
                    "multi-threaded timings suffer badly on an oversubscribed machine, try --threads 1")
    return "\n".join(head + [format_record(r) for r in report["records"]])


def compare_reports(new: dict, old: dict) -> list[dict]:
    """Per-record ratios new/old of the median seconds (< 1: the new run is faster).

    Records are matched by (name, preset, batch); records present in only one report are
    listed with ratio None. ``baseline_ratio`` compares the same-run baselines too.
    """
    _check_report(new, "the new report")
    _check_report(old, "the old report")
    old_by = {_key(r): r for r in old["records"]}
    new_by = {_key(r): r for r in new["records"]}
    rows = []
    for key in list(new_by) + [k for k in old_by if k not in new_by]:
        n, o = new_by.get(key), old_by.get(key)
        row = {"name": key[0], "preset": key[1], "batch": key[2],
               "new_seconds": None if n is None else n["seconds"], "old_seconds": None if o is None else o["seconds"],
               "ratio": None}
        if n is not None and o is not None and o["seconds"] > 0:
            row["ratio"] = n["seconds"] / o["seconds"]
            if "baseline_seconds" in n and o.get("baseline_seconds"):
                row["baseline_ratio"] = n["baseline_seconds"] / o["baseline_seconds"]
        rows.append(row)
    return rows


def format_comparison(rows: list[dict]) -> str:
    lines = [f"{'record':<18}{'preset':<7}{'B':>4}  {'new':>11}  {'old':>11}  new/old"]
    for r in rows:
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.3f}"
        if r.get("baseline_ratio") is not None:
            ratio += f"  (baselines {r['baseline_ratio']:.3f})"
        lines.append(f"{r['name']:<18}{r['preset'] or '-':<7}{r['batch']:>4}  {_fmt_s(r['new_seconds']):>11}  "
                     f"{_fmt_s(r['old_seconds']):>11}  {ratio}")
    return "\n".join(lines)


def load_report(path) -> dict:
    """A BENCH.json for ``--compare``: every record must have a name and seconds (``_is_bench_record``)."""
    from t2mlab.io import read_json

    report = read_json(path, "bench report")
    _check_report(report, str(path))  # checked now, not after the long run
    return report


def cli_bench(out, quick: bool = False, compare=None, threads: int | None = None) -> int:
    """``python -m t2mlab bench [--quick] --out BENCH.json [--compare OLD.json] [--threads N]``.

    Prints the table (and the comparison with ``compare``), writes ``out`` atomically. Each record
    goes to ``out.partial`` as it is measured, so a killed bench rerun with the same flags keeps
    what it had measured (``run_bench``'s ``journal``); the file is deleted once ``out`` is written.
    ``threads`` sets ``torch.set_num_threads`` for the run (default: torch's own choice).
    """
    if out is None or str(out) == "":
        raise T2MLabError("bench needs --out BENCH.json to write the records to")
    if not str(out).endswith(".json"):
        raise T2MLabError(f"--out must name a .json file, got {out}")
    from t2mlab.io import check_output_file

    out = check_output_file(out, "--out", (".json",))  # a folder or unwritable path fails now, not after the run
    old = load_report(compare) if compare is not None else None  # fail before the long run
    plan = quick_plan() if quick else full_plan()
    if threads is not None:
        from dataclasses import replace

        plan = replace(plan, threads=int(threads))
    journal = out.with_name(out.name + ".partial")  # a killed bench resumes from it
    report = run_bench(plan, journal=journal)
    from t2mlab.io import write_json

    write_json(out, report)
    journal.unlink(missing_ok=True)
    print()
    print(format_table(report))
    if old is not None:
        print()
        print(f"compared with {compare}:")
        print(format_comparison(compare_reports(report, old)))
    print(f"bench took {report['total_seconds']:.0f} s; records in {out}")
    return 0


__all__ = ["NAMES", "OFFICIAL_SECONDS", "BenchPlan", "quick_plan", "full_plan", "run_bench", "time_calls",
           "Times", "time_alternating", "matmul_flops", "gflops", "matmul_peak",
           "count_flops", "machine", "compare_reports", "format_table", "format_comparison", "load_report",
           "cli_bench", "autoencoder_step", "length_step", "vae_step_functions"]
