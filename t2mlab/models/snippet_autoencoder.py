"""Snippet autoencoder: frames <-> motion snippet codes (paper §3.1, Eq. 1-2).

Official classes ``MovementConvEncoder`` / ``MovementConvDecoder`` (``networks/modules.py``).
Two 1-D convolutions with kernel 4 and stride 2 give each code a 10-frame receptive field
(4 + 3 x 2; the paper says "8-frame", and 10 frames are its "around 0.5 second" at 20 fps)
and one code per 4 frames (``S = T // 4``, floor). The encoder does NOT see the 4 foot-contact
features (the paper: "foot contacts ... are not given to the encoder"); the decoder predicts
all ``D`` features, contacts included. Eq. 2 is ``autoencoder_loss``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from t2mlab.errors import T2MLabError
from t2mlab.models.common import LEAK, init_weight

N_CONTACTS = 4  # the last 4 pose features are foot contacts (HumanML3D layout)


class MovementConvEncoder(nn.Module):
    """Frames (foot contacts dropped) -> snippet codes, one per 4 frames.

    Shapes:
        motion: (B, T, D - 4) normalised features; returns codes (B, T // 4, C).
    """

    def __init__(self, input_size: int, hidden_size: int, output_size: int, dropout: float = 0.2):
        super().__init__()
        self.input_size = input_size
        # indices 0..5 are the official parameter names: main.0 and main.3 are the convolutions
        self.main = nn.Sequential(
            nn.Conv1d(input_size, hidden_size, 4, 2, 1),
            nn.Dropout(dropout),
            nn.LeakyReLU(LEAK),
            nn.Conv1d(hidden_size, output_size, 4, 2, 1),
            nn.Dropout(dropout),
            nn.LeakyReLU(LEAK),
        )
        self.out_net = nn.Linear(output_size, output_size)  # per-step Linear
        self.main.apply(init_weight)
        self.out_net.apply(init_weight)

    def forward(self, motion: torch.Tensor) -> torch.Tensor:
        if motion.dim() != 3 or motion.shape[-1] != self.input_size:
            raise T2MLabError(f"the movement encoder needs (B, T, {self.input_size}) frames "
                              f"(foot contacts removed), got {tuple(motion.shape)}.")
        if motion.shape[1] < 4:
            raise T2MLabError(f"the movement encoder needs at least 4 frames, got {motion.shape[1]}.")
        x = self.main(motion.transpose(1, 2))  # (B, C, T // 4)
        return self.out_net(x.transpose(1, 2))  # (B, S, C)


class MovementConvDecoder(nn.Module):
    """Snippet codes -> frames (all D features, contacts included), exactly 4 frames per code.

    Shapes:
        codes: (B, S, C); returns motion (B, 4 * S, D).
    """

    def __init__(self, input_size: int, hidden_size: int, output_size: int):
        super().__init__()
        self.input_size = input_size
        self.main = nn.Sequential(
            nn.ConvTranspose1d(input_size, hidden_size, 4, 2, 1),
            nn.LeakyReLU(LEAK),
            nn.ConvTranspose1d(hidden_size, output_size, 4, 2, 1),
            nn.LeakyReLU(LEAK),
        )
        self.out_net = nn.Linear(output_size, output_size)
        self.main.apply(init_weight)
        self.out_net.apply(init_weight)

    def forward(self, codes: torch.Tensor) -> torch.Tensor:
        if codes.dim() != 3 or codes.shape[-1] != self.input_size:
            raise T2MLabError(f"the movement decoder needs (B, S, {self.input_size}) codes, "
                              f"got {tuple(codes.shape)}.")
        x = self.main(codes.transpose(1, 2))  # (B, D, 4S)
        return self.out_net(x.transpose(1, 2))  # (B, T, D)


def build_autoencoder(dim_pose: int, enc_hidden: int, dec_hidden: int, latent: int,
                      dropout: float = 0.2) -> tuple[MovementConvEncoder, MovementConvDecoder]:
    """The encoder/decoder pair for ``dim_pose`` features (the encoder sees D - 4 of them)."""
    enc = MovementConvEncoder(dim_pose - N_CONTACTS, enc_hidden, latent, dropout)
    dec = MovementConvDecoder(latent, dec_hidden, dim_pose)
    return enc, dec


def drop_contacts(motion: torch.Tensor) -> torch.Tensor:
    """The encoder input: every feature but the 4 foot contacts.  (B, T, D) -> (B, T, D-4)."""
    return motion[..., :-N_CONTACTS]


def autoencoder_loss(recon: torch.Tensor, motion: torch.Tensor, codes: torch.Tensor,
                     lambda_sparsity: float = 0.001, lambda_smooth: float = 0.001
                     ) -> dict[str, torch.Tensor]:
    """Eq. 2 with the official means: L1(recon) + l_sp * mean|c| + l_sm * L1(c[1:], c[:-1]).

    The paper writes sums; the official trainer uses means (``L1Loss`` and ``mean(abs)``),
    which only rescales the three terms together with the lambdas; kept for parity.

    Shapes:
        recon, motion: (B, T, D); codes: (B, S, C). Returns a dict with 'loss', 'rec',
        'sparsity', 'smooth' scalars.
    """
    if recon.shape != motion.shape:
        raise T2MLabError(f"reconstruction {tuple(recon.shape)} and motion {tuple(motion.shape)} "
                          "must have the same shape; crop the motion to 4 * S frames.")
    rec = F.l1_loss(recon, motion)
    sparsity = codes.abs().mean()
    if codes.shape[1] > 1:
        smooth = F.l1_loss(codes[:, 1:], codes[:, :-1])
    else:
        smooth = codes.new_zeros(())
    loss = rec + lambda_sparsity * sparsity + lambda_smooth * smooth
    return {"loss": loss, "rec": rec, "sparsity": sparsity, "smooth": smooth}


@torch.no_grad()
def start_code(encoder: MovementConvEncoder) -> torch.Tensor:
    """The generator's first 'previous snippet': the encoder's code for 4 all-zero frames.

    Zero in normalised space is the dataset-mean pose (official: ``mov_enc(zeros(B, 4, D-4))``,
    encoder in eval mode, detached; there is no learned start token).

    Shapes:
        returns (C,).
    """
    was_training = encoder.training
    encoder.eval()
    p = next(encoder.parameters())
    code = encoder(torch.zeros(1, 4, encoder.input_size, dtype=p.dtype, device=p.device))[0, 0]
    encoder.train(was_training)
    return code  # (C,)
