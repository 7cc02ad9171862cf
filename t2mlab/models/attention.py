"""Local word attention (paper §3.3, Eq. 4): the generator's memory queries the words.

Official class ``AttLayer(query_dim, key_dim, value_dim)``:
Q = W_q h (with bias), K = W_k w (NO bias), V = W_v w (with bias),
weights = softmax_over_words(K . Q / sqrt(d_att)), output = sum_w weight_w V_w.

Two departures, both switchable:
- Padding mask. The official code has none: a padded (zero) word vector gets key 0, score 0,
  and still takes softmax mass (its value is W_v's bias). Here ``mask`` (B, L) bool, True =
  a real word, removes padded words from the softmax. Pass ``mask=None`` for the official
  behaviour (``vae.attention_mask=false``).
- Speed. Keys and values do not change while a sequence is generated, so ``precompute``
  projects them ONCE per sequence. ``forward`` (projection and ``step`` together) is the
  official step, used by ``TemporalVAE.plain_loop``; the fast loop (``TemporalVAE._loop``)
  calls ``precompute`` once and, at each step, projects only the query and uses ``softmax``,
  with the value projection already pushed through the input layers.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from t2mlab.models.common import init_weight


class AttLayer(nn.Module):
    """Scaled dot-product attention of one query over the caption's words.

    Shapes (Hq = the query's size, the generator's hidden; Hw = a word feature's, 2 H_text;
    A = ``vae.att_dim``):
        query (B, Hq), words (B, L, Hw), mask (B, L) or None -> output (B, A), weights (B, L).
    """

    def __init__(self, query_dim: int, key_dim: int, value_dim: int):
        super().__init__()
        self.dim = value_dim
        self.W_q = nn.Linear(query_dim, value_dim)
        self.W_k = nn.Linear(key_dim, value_dim, bias=False)
        self.W_v = nn.Linear(key_dim, value_dim)
        self.apply(init_weight)

    def precompute(self, words: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Project keys and values once per sequence.  (B, L, Hw) -> K (B, L, A), V (B, L, A)."""
        return self.W_k(words), self.W_v(words)

    def softmax(self, dots: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """Weights from the dot products K q (B, L): scaled by 1/sqrt(A), masked, softmax."""
        scores = dots / math.sqrt(self.dim)  # (B, L)
        if mask is not None:
            scores = scores.masked_fill(~mask, float("-inf"))
        return torch.softmax(scores, dim=-1)  # (B, L)

    def step(self, query: torch.Tensor, keys: torch.Tensor, values: torch.Tensor,
             mask: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """One time step with precomputed K, V.  query (B, Hq) -> output (B, A), weights (B, L)."""
        q = self.W_q(query)  # (B, A)
        w = self.softmax(torch.bmm(keys, q.unsqueeze(-1)).squeeze(-1), mask)  # (B, L)
        out = torch.bmm(w.unsqueeze(1), values).squeeze(1)  # (B, A)
        return out, w

    def forward(self, query: torch.Tensor, words: torch.Tensor,
                mask: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        keys, values = self.precompute(words)
        return self.step(query, keys, values, mask)


def padding_mask(cap_len: torch.Tensor, max_len: int) -> torch.Tensor:
    """True at real words.  cap_len (B,) -> (B, L) bool."""
    return torch.arange(max_len, device=cap_len.device).unsqueeze(0) < cap_len.unsqueeze(1)
