"""Opt-in bfloat16 matmuls for the temporal VAE (``train.precision``; speed, never the default).

``"float32"`` (the default) is exact single precision throughout. ``"bf16"`` wraps the VAE's
forward pass in ``torch.autocast(device, dtype=torch.bfloat16)``: the matrix products of the
forward pass, and through autocast's recorded casts and ``deferred.py`` those of the backward
pass, run in bfloat16 with float32 accumulation, while the weights, the optimiser state and the
element-wise maths (GRU gates, LayerNorm, losses) stay float32. The mathematics is the same;
the rounding is not (about 3 significant digits per product), so a bf16 run does not
reproduce a float32 run's numbers. It pays off on CPUs with bf16 matrix units (AMX,
AVX512-BF16) and on CUDA GPUs. On a CPU without them the bf16 products are emulated: on the
2-core AMD EPYC (Zen 2, AVX2 only) a paper-size training step took 153.6 s against 8.4 s in
float32 (18x slower) and a generated batch of 32 2.5x longer, so ``precision_context`` warns
there (``bf16_units``). ``python -m t2mlab bench`` times both in one run.
"""

from __future__ import annotations

import contextlib

import torch

from t2mlab.config import PRECISIONS
from t2mlab.errors import T2MLabError, warn
from t2mlab.provenance import cpuinfo


def check_precision(precision: str) -> str:
    if precision not in PRECISIONS:
        raise T2MLabError(f"unknown precision {precision!r}; choose 'float32' (default) or 'bf16'.")
    return precision


BF16_FLAGS = frozenset({"avx512_bf16", "amx_bf16", "amx_tile"})


def bf16_units() -> tuple[str, ...]:
    """This CPU's bf16 matrix-unit flags (``/proc/cpuinfo``; empty where it has none or no such file)."""
    return tuple(sorted(set(cpuinfo("flags").split()) & BF16_FLAGS))


_warned = {"emulated_bf16": False}


def precision_context(precision: str = "float32", device="cpu"):
    """The autocast region of ``precision`` on ``device`` (a torch.device or a string like "cuda:0").

    bf16 on a CPU without bf16 matrix units warns, once per process, that it is much slower.
    """
    check_precision(precision)
    if precision == "float32":
        return contextlib.nullcontext()
    device_type = torch.device(device).type
    if device_type == "cpu" and not _warned["emulated_bf16"] and not bf16_units():
        _warned["emulated_bf16"] = True
        warn("train.precision=bf16 on a CPU without bf16 matrix units (AVX512-BF16 or AMX) "
             "runs emulated bf16 products, far slower than float32 (an 18x slower "
             "paper-size training step measured on an AMD EPYC); use --set "
             "train.precision=float32 (the default) here.")
    return torch.autocast(device_type, dtype=torch.bfloat16)


__all__ = ["BF16_FLAGS", "PRECISIONS", "bf16_units", "check_precision", "precision_context"]
