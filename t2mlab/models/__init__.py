"""The T2M networks (paper §3.1-3.3), built from a ``RunConfig`` at any preset size.

Official class names are kept so readers can map between the two codebases:

| t2mlab                        | official (``networks/modules.py``) | checkpoint key |
|-------------------------------|------------------------------------|----------------|
| ``MovementConvEncoder``       | ``MovementConvEncoder``            | ``mov_enc``    |
| ``MovementConvDecoder``       | ``MovementConvDecoder``            | ``mov_dec``    |
| ``TextEncoderBiGRU``          | ``TextEncoderBiGRU``               | ``text_enc``   |
| ``AttLayer``                  | ``AttLayer``                       | ``att_layer``  |
| ``TextDecoder`` (prior)       | ``TextDecoder``                    | ``seq_pri``    |
| ``TextDecoder`` (posterior)   | ``TextDecoder``                    | ``seq_post``   |
| ``TextVAEDecoder`` (generator)| ``TextVAEDecoder``                 | ``seq_dec``    |
| ``MotionLenEstimatorBiGRU``   | ``MotionLenEstimatorBiGRU``        | ``estimator``  |
| ``TextEncoderBiGRUCo``        | ``TextEncoderBiGRUCo``             | ``text_encoder``   |
| ``MotionEncoderBiGRUCo``      | ``MotionEncoderBiGRUCo``           | ``motion_encoder`` |

``TemporalVAE`` bundles the text encoder, attention, prior, posterior and generator and runs
the per-step loop; ``t2mlab.models.official`` loads the released checkpoints.
"""

from __future__ import annotations

from t2mlab.models.attention import AttLayer, padding_mask
from t2mlab.models.common import count_parameters, init_weight
from t2mlab.models.evaluator import MotionEncoderBiGRUCo, TextEncoderBiGRUCo, contrastive_loss
from t2mlab.models.length_estimator import MotionLenEstimatorBiGRU, sample_snippet_lengths
from t2mlab.models.snippet_autoencoder import (
    MovementConvDecoder, MovementConvEncoder, autoencoder_loss, build_autoencoder, drop_contacts,
    start_code,
)
from t2mlab.models.temporal_vae import (
    PositionalEncoding, TemporalVAE, TextDecoder, TextVAEDecoder, VAEOutput, kl_divergence,
    vae_losses,
)
from t2mlab.models.text_encoder import BiGRUFrontEnd, TextEncoderBiGRU


def build_movement_autoencoder(cfg) -> tuple[MovementConvEncoder, MovementConvDecoder]:
    """The snippet autoencoder at ``cfg`` sizes (only used when ``vae.snippets`` is on)."""
    a = cfg.autoencoder
    return build_autoencoder(cfg.data.dim_pose, a.enc_hidden, a.dec_hidden, a.latent, a.dropout)


def build_length_estimator(cfg) -> MotionLenEstimatorBiGRU:
    return MotionLenEstimatorBiGRU(cfg.text.word_dim, cfg.text.pos_dim, cfg.length.hidden,
                                   cfg.length.n_bins)


def build_temporal_vae(cfg) -> TemporalVAE:
    return TemporalVAE(cfg)


def build_evaluator(cfg) -> tuple[TextEncoderBiGRUCo, MotionEncoderBiGRUCo]:
    """The evaluator's two encoders; the motion side reads ``autoencoder.latent``-d codes."""
    e = cfg.evaluator
    text = TextEncoderBiGRUCo(cfg.text.word_dim, cfg.text.pos_dim, e.text_hidden, e.coemb)
    motion = MotionEncoderBiGRUCo(cfg.autoencoder.latent, e.motion_hidden, e.coemb)
    return text, motion


__all__ = [
    "AttLayer", "padding_mask", "count_parameters", "init_weight", "MotionEncoderBiGRUCo",
    "TextEncoderBiGRUCo", "contrastive_loss", "MotionLenEstimatorBiGRU", "sample_snippet_lengths",
    "MovementConvDecoder", "MovementConvEncoder", "autoencoder_loss", "build_autoencoder",
    "drop_contacts", "start_code", "PositionalEncoding", "TemporalVAE", "TextDecoder",
    "TextVAEDecoder", "VAEOutput", "kl_divergence", "vae_losses", "BiGRUFrontEnd",
    "TextEncoderBiGRU", "build_movement_autoencoder", "build_length_estimator",
    "build_temporal_vae", "build_evaluator",
]
