"""BiGRU text encoder: word vectors + POS -> word features and a sentence feature (§3.3).

Official class ``TextEncoderBiGRU``. The POS one-hot goes through a Linear layer and is
ADDED to the 300-d word vector (paper: "fed into an embedding layer and added to word
embedding vectors"), then a Linear layer and a bidirectional GRU with a learned initial
hidden state. The sentence feature is [h_fwd_final, h_bwd_final]; the word features feed
the local word attention (Eq. 4).

``BiGRUFrontEnd`` is the shared front-end (``hidden``, ``pos_emb``, ``input_emb``, ``gru``,
the official parameter names) reused by the length estimator and the evaluator's text
encoder. Sequences are packed with ``enforce_sorted=False``: callers need not sort a batch
by caption length (the official code must); PyTorch sorts and unsorts internally.

Official quirk kept behind ``official_flip`` (default True, the released model was trained
with it): the backward half of each word feature is flipped over the valid length, so
position t holds [h_fwd_t, h_bwd_{len-1-t}], misaligned with the word. With
``official_flip=False`` position t holds [h_fwd_t, h_bwd_t] (the textbook BiGRU output).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn.utils.rnn import pack_padded_sequence, pad_packed_sequence

from t2mlab.errors import T2MLabError
from t2mlab.models.common import as_lengths, check_finite, init_weight


class BiGRUFrontEnd(nn.Module):
    """word_emb (+ pos_emb(pos_onehot)) -> input_emb -> BiGRU, with learned h0 (2, 1, H).

    ``use_pos=False`` (the "w/o PoS" ablation) builds no ``pos_emb`` and ignores the POS input.
    """

    def __init__(self, word_size: int, pos_size: int, hidden_size: int, use_pos: bool = True):
        super().__init__()
        self.word_size, self.pos_size, self.hidden_size = word_size, pos_size, hidden_size
        self.use_pos = use_pos
        self.hidden = nn.Parameter(torch.randn(2, 1, hidden_size))
        self.pos_emb = nn.Linear(pos_size, word_size) if use_pos else None
        self.input_emb = nn.Linear(word_size, hidden_size)
        self.gru = nn.GRU(hidden_size, hidden_size, batch_first=True, bidirectional=True)
        if self.pos_emb is not None:
            self.pos_emb.apply(init_weight)
        self.input_emb.apply(init_weight)

    def run_gru(self, word_emb: torch.Tensor, pos_onehot: torch.Tensor | None, cap_len,
                need_sequence: bool) -> tuple[torch.Tensor | None, torch.Tensor, torch.Tensor]:
        """Shapes: word_emb (B, L, E), pos_onehot (B, L, P), cap_len (B,) ->
        sequence (B, L, 2H) or None, final states (B, 2H), lengths (B,) int64 on CPU."""
        if word_emb.dim() != 3 or word_emb.shape[-1] != self.word_size:
            raise T2MLabError(f"word_emb must be (B, L, {self.word_size}), got {tuple(word_emb.shape)}.")
        B, L, _ = word_emb.shape
        lengths = as_lengths(cap_len, B, L, "cap_len")
        check_finite(word_emb, "word_emb")
        x = word_emb
        if self.use_pos:
            if pos_onehot is None or pos_onehot.shape[:2] != (B, L) or pos_onehot.shape[-1] != self.pos_size:
                got = None if pos_onehot is None else tuple(pos_onehot.shape)
                raise T2MLabError(f"pos_onehot must be (B, L, {self.pos_size}) = ({B}, {L}, "
                                  f"{self.pos_size}), got {got}.")
            x = x + self.pos_emb(pos_onehot)  # added, not concatenated  # (B, L, E)
        x = self.input_emb(x)  # (B, L, H)
        h0 = self.hidden.expand(2, B, self.hidden_size).contiguous()  # (2, B, H)
        packed = pack_padded_sequence(x, lengths, batch_first=True, enforce_sorted=False)
        seq, last = self.gru(packed, h0)
        final = torch.cat([last[0], last[1]], dim=-1)  # (B, 2H)
        if not need_sequence:
            return None, final, lengths
        seq, _ = pad_packed_sequence(seq, batch_first=True, total_length=L)  # (B, L, 2H), zero pads
        return seq, final, lengths


def flip_backward(seq: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
    """Official quirk: reverse the backward half of each sequence within its valid length.

    Shapes: seq (B, L, 2H), lengths (B,) -> (B, L, 2H); padded positions are untouched.
    """
    B, L, H2 = seq.shape
    H = H2 // 2
    t = torch.arange(L).unsqueeze(0)  # (1, L)
    lens = lengths.unsqueeze(1)  # (B, 1)
    src = torch.where(t < lens, lens - 1 - t, t).to(seq.device)  # (B, L)
    bwd = torch.gather(seq[..., H:], 1, src.unsqueeze(-1).expand(B, L, H))  # (B, L, H)
    return torch.cat([seq[..., :H], bwd], dim=-1)


class TextEncoderBiGRU(BiGRUFrontEnd):
    """The generator's text encoder (official ``TextEncoderBiGRU``).

    Shapes:
        word_emb (B, L, E), pos_onehot (B, L, P) (ignored when ``use_pos=False``), cap_len (B,)
        -> word features (B, L, 2H) (zero at padded positions) and sentence feature (B, 2H).
    """

    def __init__(self, word_size: int, pos_size: int, hidden_size: int, use_pos: bool = True,
                 official_flip: bool = True):
        super().__init__(word_size, pos_size, hidden_size, use_pos)
        self.official_flip = official_flip

    @property
    def output_size(self) -> int:
        return 2 * self.hidden_size

    def forward(self, word_emb: torch.Tensor, pos_onehot: torch.Tensor | None, cap_len
                ) -> tuple[torch.Tensor, torch.Tensor]:
        seq, sentence, lengths = self.run_gru(word_emb, pos_onehot, cap_len, need_sequence=True)
        if self.official_flip:
            seq = flip_backward(seq, lengths)  # official misalignment, kept for parity
        return seq, sentence  # (B, L, 2H), (B, 2H)
