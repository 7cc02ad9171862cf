"""Text2length: a distribution over motion lengths in 4-frame bins (paper §3.2, §10).

Official class ``MotionLenEstimatorBiGRU``: the BiGRU text front-end, then an MLP on the
final states, 2H -> H -> H/2 -> H/4 -> n_bins (1024 -> 512 -> 256 -> 128 -> 50 at paper size)
with LayerNorm + LeakyReLU between. Bin k means k snippets = 4k frames; trained with cross
entropy on ``m_len // 4``. ``sample_snippet_lengths`` is the official sampling rule: draw from
the softmax, and redraw up to ``resample`` more times while the draw is below
``min_mov_length`` (the last draw is kept even if still short).
"""

from __future__ import annotations

import torch
from torch import nn

from t2mlab.errors import T2MLabError
from t2mlab.models.common import init_weight, linear_ln_lrelu
from t2mlab.models.text_encoder import BiGRUFrontEnd


class MotionLenEstimatorBiGRU(BiGRUFrontEnd):
    """Caption -> logits over ``n_bins`` snippet counts.

    Shapes:
        word_emb (B, L, E), pos_onehot (B, L, P), cap_len (B,) -> logits (B, n_bins).
    """

    def __init__(self, word_size: int, pos_size: int, hidden_size: int, n_bins: int = 50):
        super().__init__(word_size, pos_size, hidden_size, use_pos=True)
        h = hidden_size
        self.n_bins = n_bins
        # indices 0, 3, 6, 9 are the Linears (official names output.0 ... output.9)
        self.output = nn.Sequential(
            *linear_ln_lrelu(2 * h, h),
            *linear_ln_lrelu(h, h // 2),
            *linear_ln_lrelu(h // 2, h // 4),
            nn.Linear(h // 4, n_bins),
        )
        self.output.apply(init_weight)

    def forward(self, word_emb: torch.Tensor, pos_onehot: torch.Tensor, cap_len) -> torch.Tensor:
        _, final, _ = self.run_gru(word_emb, pos_onehot, cap_len, need_sequence=False)
        return self.output(final)  # (B, n_bins)


def sample_snippet_lengths(logits: torch.Tensor, generator: torch.Generator | None = None,
                           min_mov_length: int = 10, resample: int = 2) -> torch.Tensor:
    """Draw one snippet count per row from softmax(logits), official resampling rule (§10).

    Shapes:
        logits (B, n_bins) -> snippet counts (B,) int64 (multiply by 4 for frames).
    """
    if logits.dim() != 2:
        raise T2MLabError(f"length logits must be (B, n_bins), got {tuple(logits.shape)}.")
    # drawn on the CPU so a CPU torch.Generator seeds it whatever device the model is on
    probs = torch.softmax(logits.detach().float().cpu(), dim=-1)
    draw = torch.multinomial(probs, 1, generator=generator).squeeze(1)  # (B,)
    for _ in range(resample):
        short = draw < min_mov_length
        if not bool(short.any()):
            break
        redraw = torch.multinomial(probs, 1, generator=generator).squeeze(1)
        draw = torch.where(short, redraw, draw)
    return draw.to(logits.device)
