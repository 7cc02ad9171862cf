"""Small pieces every T2M network shares (official ``networks/modules.py`` conventions, §3.1).

- ``init_weight``: Xavier-normal weights and zero biases for Linear / Conv1d /
  ConvTranspose1d layers (GRU, GRUCell and LayerNorm keep the PyTorch defaults).
- ``linear_ln_lrelu``: the Linear + LayerNorm + LeakyReLU(0.2) block used by the MLPs; built
  as a flat ``nn.Sequential`` so its parameters keep the official index names
  (``emb.0.weight``, ``emb.1.weight``, ...).
- ``as_lengths``: turn a caption/motion length argument into a 1-D int64 CPU tensor.
"""

from __future__ import annotations

import torch
from torch import nn

from t2mlab.errors import T2MLabError

LEAK = 0.2  # every activation in the official networks is LeakyReLU(0.2)


def init_weight(m: nn.Module) -> None:
    """Official ``init_weight``: Xavier-normal weight, zero bias (apply with ``module.apply``)."""
    if isinstance(m, (nn.Linear, nn.Conv1d, nn.ConvTranspose1d)):
        nn.init.xavier_normal_(m.weight)
        if m.bias is not None:
            nn.init.zeros_(m.bias)


def linear_ln_lrelu(n_in: int, n_out: int) -> list[nn.Module]:
    """Linear -> LayerNorm -> LeakyReLU(0.2), as three modules to splice into a Sequential."""
    return [nn.Linear(n_in, n_out), nn.LayerNorm(n_out), nn.LeakyReLU(LEAK)]


def as_lengths(lengths, batch: int, max_len: int, what: str) -> torch.Tensor:
    """Validate lengths (B,) in [1, max_len] and return them as an int64 CPU tensor."""
    t = torch.as_tensor(lengths).detach().to("cpu")
    if t.dtype.is_floating_point:
        if not torch.all(t == t.round()):
            raise T2MLabError(f"{what} must be whole numbers; round them before calling.")
        t = t.round()
    t = t.long().reshape(-1)
    if t.numel() != batch:
        raise T2MLabError(f"{what} has {t.numel()} entries for a batch of {batch}; give one per item.")
    if batch and (int(t.min()) < 1 or int(t.max()) > max_len):
        raise T2MLabError(f"{what} must lie in 1..{max_len}, got {t.tolist()}; fix the lengths.")
    return t


def check_finite(x: torch.Tensor, what: str) -> None:
    """Raise a clear error if ``x`` contains NaN or inf (checked at model boundaries)."""
    if not torch.isfinite(x).all():
        raise T2MLabError(f"{what} contains NaN or inf values; clean the input before calling.")


def count_parameters(module: nn.Module) -> int:
    """Number of trainable-or-not parameters (buffers such as the PE table excluded)."""
    return sum(p.numel() for p in module.parameters())
