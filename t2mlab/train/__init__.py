"""Training of the three T2M stages (paper §3; official-t2m-code.md §1.2, §4, §5).

- ``dataset``: torch datasets and seeded batching (official ``MotionDatasetV2``,
  ``Text2MotionDataset``, ``Text2MotionDatasetV2``, ``collate_fn``);
- ``autoencoder``: stage 1, the snippet autoencoder (Eq. 2);
- ``length``: stage 2, text2length (cross entropy over 50 bins);
- ``vae``: stage 3, the temporal VAE with the curriculum and scheduled sampling (Eq. 6);
- ``loop``: seeds, checkpoints, loss logs, budgets and resume shared by the stages;
- ``runner``: the run folder, ``train_run`` and ``cli_train``.
"""

from t2mlab.train.dataset import (
    EpochBatchSampler,
    MotionWindowDataset,
    TextMotionDataset,
    TextMotionEvalDataset,
    collate,
    make_loader,
    run_mean_std,
    split_seed,
    text_datasets,
)
from t2mlab.train.loop import STAGES, StageStopped, read_losses


def __getattr__(name):
    # the stage functions import the models; load them on first use
    lazy = {
        "train_autoencoder": "t2mlab.train.autoencoder", "train_length_estimator": "t2mlab.train.length",
        "train_vae": "t2mlab.train.vae", "train_run": "t2mlab.train.runner", "cli_train": "t2mlab.train.runner",
        "prepare_run": "t2mlab.train.runner", "stage_hashes": "t2mlab.train.runner",
    }
    if name in lazy:
        import importlib

        return getattr(importlib.import_module(lazy[name]), name)
    raise AttributeError(name)


__all__ = [
    "EpochBatchSampler", "MotionWindowDataset", "TextMotionDataset", "TextMotionEvalDataset", "collate",
    "make_loader", "run_mean_std", "split_seed", "text_datasets", "STAGES", "StageStopped", "read_losses",
    "train_autoencoder", "train_length_estimator", "train_vae", "train_run", "cli_train", "prepare_run",
    "stage_hashes",
]
