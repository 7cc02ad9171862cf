"""Opt-in bfloat16 matmuls for the temporal VAE (``train.precision``; speed, never the default).

``"float32"`` (the default) is exact single precision throughout. ``"bf16"`` wraps the VAE's
forward pass in ``torch.autocast(device, dtype=torch.bfloat16)``: the matrix products of the
forward pass, and through autocast's recorded casts and ``deferred.py`` those of the backward
pass, run in bfloat16 with float32 accumulation, while the weights, the optimiser state and the
element-wise maths (GRU gates, LayerNorm, losses) stay float32. The mathematics is the same;
the rounding is not (about 3 significant digits per product), so a bf16 run does not
reproduce a float32 run's numbers. It pays off on CPUs with bf16 matrix units (AMX,
AVX512-BF16) and on CUDA GPUs; elsewhere it can be slower. ``python -m t2mlab bench`` times
both in one run.
"""

from __future__ import annotations

import contextlib

import torch

from t2mlab.config import PRECISIONS
from t2mlab.errors import T2MLabError


def check_precision(precision: str) -> str:
    if precision not in PRECISIONS:
        raise T2MLabError(f"unknown precision {precision!r}; choose 'float32' (default) or 'bf16'.")
    return precision


def precision_context(precision: str = "float32", device="cpu"):
    """The autocast region of ``precision`` on ``device`` (a torch.device or a string like "cuda:0")."""
    check_precision(precision)
    if precision == "float32":
        return contextlib.nullcontext()
    device_type = torch.device(device).type
    return torch.autocast(device_type, dtype=torch.bfloat16)


__all__ = ["PRECISIONS", "check_precision", "precision_context"]
