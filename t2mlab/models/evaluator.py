"""Text-motion matching evaluator: the fixed instrument behind R-precision, FID, ... (§11.1).

Official classes ``TextEncoderBiGRUCo`` and ``MotionEncoderBiGRUCo`` and the Hadsell-style
``ContrastiveLoss(margin=10)``. The motion side reads the FROZEN movement encoder's snippet
codes (lengths ``m_len // 4``, packed); the text side always uses POS tags (the "w/o PoS"
ablation only touches the generator). Embeddings are not L2-normalised.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn
from torch.nn.utils.rnn import pack_padded_sequence

from t2mlab.errors import T2MLabError
from t2mlab.models.common import as_lengths, init_weight, linear_ln_lrelu
from t2mlab.models.text_encoder import BiGRUFrontEnd


class TextEncoderBiGRUCo(BiGRUFrontEnd):
    """Caption -> co-embedding.

    Shapes: word_emb (B, L, E), pos_onehot (B, L, P), cap_len (B,) -> (B, out).
    """

    def __init__(self, word_size: int, pos_size: int, hidden_size: int, output_size: int):
        super().__init__(word_size, pos_size, hidden_size, use_pos=True)
        self.output_net = nn.Sequential(*linear_ln_lrelu(2 * hidden_size, hidden_size),
                                        nn.Linear(hidden_size, output_size))
        self.output_net.apply(init_weight)

    def forward(self, word_emb, pos_onehot, cap_len) -> torch.Tensor:
        _, final, _ = self.run_gru(word_emb, pos_onehot, cap_len, need_sequence=False)
        return self.output_net(final)  # (B, out)


class MotionEncoderBiGRUCo(nn.Module):
    """Snippet codes -> co-embedding.

    Shapes: codes (B, S, C), lengths (B,) in snippets (= m_len // 4) -> (B, out).
    """

    def __init__(self, input_size: int, hidden_size: int, output_size: int):
        super().__init__()
        self.input_size, self.hidden_size = input_size, hidden_size
        self.input_emb = nn.Linear(input_size, hidden_size)
        self.gru = nn.GRU(hidden_size, hidden_size, batch_first=True, bidirectional=True)
        self.output_net = nn.Sequential(*linear_ln_lrelu(2 * hidden_size, hidden_size),
                                        nn.Linear(hidden_size, output_size))
        self.hidden = nn.Parameter(torch.randn(2, 1, hidden_size))
        self.input_emb.apply(init_weight)
        self.output_net.apply(init_weight)

    def forward(self, codes: torch.Tensor, lengths) -> torch.Tensor:
        if codes.dim() != 3 or codes.shape[-1] != self.input_size:
            raise T2MLabError(f"the evaluator's motion encoder needs (B, S, {self.input_size}) "
                              f"snippet codes, got {tuple(codes.shape)}.")
        B, S, _ = codes.shape
        lens = as_lengths(lengths, B, S, "motion lengths (in snippets)")
        x = self.input_emb(codes)  # (B, S, Hm)
        h0 = self.hidden.expand(2, B, self.hidden_size).contiguous()
        packed = pack_padded_sequence(x, lens, batch_first=True, enforce_sorted=False)
        _, last = self.gru(packed, h0)
        return self.output_net(torch.cat([last[0], last[1]], dim=-1))  # (B, out)


def contrastive_loss(text_emb: torch.Tensor, motion_emb: torch.Tensor, margin: float = 10.0,
                     generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
    """Hadsell contrastive loss with one cyclic-shift negative per pair (official trainer).

    L = mean(d(t_i, m_i)^2) + mean(max(0, margin - d(t_i, m_{(i+s) mod B}))^2), with one
    shift s drawn uniformly from [0, B-2] per batch. s = 0 (negative = positive) is possible,
    as in the official ``randint(0, bs-1)``; kept for parity.

    Shapes: text_emb, motion_emb (B, out) -> dict of scalars 'loss', 'pos', 'neg', and
    'shift' (int tensor).
    """
    if text_emb.shape != motion_emb.shape or text_emb.dim() != 2:
        raise T2MLabError(f"text and motion embeddings must both be (B, out), got "
                          f"{tuple(text_emb.shape)} and {tuple(motion_emb.shape)}.")
    B = text_emb.shape[0]
    if B < 2:
        raise T2MLabError("the contrastive loss needs a batch of at least 2 pairs.")
    shift = torch.randint(0, B - 1, (1,), generator=generator)
    neg_motion = torch.roll(motion_emb, shifts=-int(shift), dims=0)  # row i -> m_{(i+s) mod B}
    d_pos = F.pairwise_distance(text_emb, motion_emb)  # (B,)
    d_neg = F.pairwise_distance(text_emb, neg_motion)
    pos = (d_pos ** 2).mean()
    neg = (torch.clamp(margin - d_neg, min=0.0) ** 2).mean()
    return {"loss": pos + neg, "pos": pos, "neg": neg, "shift": shift}
