"""Motion-language data in the HumanML3D layout: captions, folders, items, statistics, checks.

- ``captions``: the ``caption#word/POS ...#start#end`` line format.
- ``humanml3d``: ``HumanML3DFolder`` (read), ``write_dataset`` and ``make_splits`` (write).
- ``items``: items as the official ``Text2MotionDataset`` builds them (sub-clips at 20 fps,
  length filter), random caption / length / crop draws, split statistics.
- ``normalize``: Mean/Std the HumanML3D way and the official ``feat_bias`` training std.
- ``check``: ``python -m t2mlab data check DIR``.
- ``synthetic``: the embedded procedural corpus (written with ``write_dataset``).
"""

from t2mlab.data.captions import (
    UPOS_TAGS,
    Caption,
    format_caption_line,
    format_texts,
    parse_caption_line,
    read_texts,
)
from t2mlab.data.check import CheckReport, Problem, check_dataset, cli_data_check, format_report
from t2mlab.data.humanml3d import DATASETS, SPLITS, DatasetSpec, HumanML3DFolder, make_splits, write_dataset
from t2mlab.data.items import (
    MotionItem,
    SplitStats,
    build_items,
    crop_length,
    item_features,
    items_for,
    length_and_caption_stats,
    random_caption,
    random_crop,
)
from t2mlab.data.normalize import (
    denormalize,
    feature_groups,
    group_average,
    joints_for_dim,
    mean_std,
    normalize,
    training_std,
)

__all__ = [
    "UPOS_TAGS", "Caption", "format_caption_line", "format_texts", "parse_caption_line", "read_texts",
    "CheckReport", "Problem", "check_dataset", "cli_data_check", "format_report",
    "DATASETS", "SPLITS", "DatasetSpec", "HumanML3DFolder", "make_splits", "write_dataset",
    "MotionItem", "SplitStats", "build_items", "crop_length", "item_features", "items_for", "length_and_caption_stats",
    "random_caption", "random_crop",
    "denormalize", "feature_groups", "group_average", "joints_for_dim", "mean_std", "normalize", "training_std",
]
