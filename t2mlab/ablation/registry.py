"""The registered ablation variants of the paper's Table 4 (and the "w/ real length" row).

Each variant is a name, the paper's label and the config overrides that make it (the
switches are plain fields of ``t2mlab.config``; architecture.md, "What each ablation means
here"). ``full`` is the reference every other variant is compared with.

The paper's numbers (Guo et al., CVPR 2022, HumanML3D test set, 20 replications, mean and
95% half-width) are kept here as constants for the comparison section of a report:
Table 4 (the ablations, R-precision and FID only) and Table 2 ("Ours", "Ours w/ real
length" and "Real motions" on all seven metrics). The "Ours" row is the same in both.
"""

from __future__ import annotations

from dataclasses import dataclass

from t2mlab.errors import T2MLabError

REFERENCE = "full"


@dataclass(frozen=True)
class Variant:
    """One row of an ablation table: a name, its label in the paper and its overrides."""

    name: str
    label: str
    overrides: tuple[str, ...]
    meaning: str


VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in (
        Variant("full", "Ours", (), "the paper's model"),
        Variant("wo_snc", "w/o SnC", ("vae.snippets=false",),
                "no snippet autoencoder: the temporal VAE steps over pose frames"),
        Variant("wo_att", "w/o Att", ("vae.attention=false",),
                "no word attention: a fixed projection of the sentence feature at every step"),
        Variant("wo_pos", "w/o PoS", ("text.pos_tags=false",),
                "the generator's text encoder gets no part-of-speech one-hot"),
        Variant("wo_poe", "w/o PoE", ("vae.tta_encoding=false",),
                "no time-to-arrival positional encoding in prior, posterior and generator"),
        Variant("real_length", "Ours w/ real length", ("generate.length_estimator=false",),
                "ground-truth lengths instead of text2length samples"),
    )
}


def get_variant(name: str) -> Variant:
    """The registered variant ``name`` (a clear error naming the registered ones otherwise)."""
    if name not in VARIANTS:
        raise T2MLabError(f"unknown variant {name!r}; registered variants are {', '.join(VARIANTS)} "
                          "(or give a new variant its own overrides and label in the spec).")
    return VARIANTS[name]


# Paper numbers: {variant: {metric: (mean, 95% half-width)}}; metric keys as t2mlab.eval.protocol.METRICS.
#: Guo et al. 2022, Table 4 ("Ablation study on the HumanML3D dataset"): R-precision and FID.
PAPER_TABLE4: dict[str, dict[str, tuple[float, float]]] = {
    "full": {"top1": (0.455, 0.003), "top2": (0.636, 0.003), "top3": (0.736, 0.002), "fid": (1.087, 0.021)},
    "wo_snc": {"top1": (0.370, 0.002), "top2": (0.538, 0.003), "top3": (0.642, 0.003), "fid": (1.200, 0.027)},
    "wo_att": {"top1": (0.396, 0.002), "top2": (0.570, 0.002), "top3": (0.674, 0.003), "fid": (1.833, 0.032)},
    "wo_pos": {"top1": (0.443, 0.003), "top2": (0.622, 0.003), "top3": (0.723, 0.003), "fid": (1.157, 0.016)},
    "wo_poe": {"top1": (0.444, 0.005), "top2": (0.627, 0.003), "top3": (0.729, 0.002), "fid": (1.229, 0.020)},
}
#: Guo et al. 2022, Table 2 ("Quantitative evaluation on the HumanML3D test set"): all seven metrics.
PAPER_TABLE2: dict[str, dict[str, tuple[float, float]]] = {
    "real motions": {"top1": (0.511, 0.003), "top2": (0.703, 0.003), "top3": (0.797, 0.002),
                     "fid": (0.002, 0.000), "mm_dist": (2.974, 0.008), "diversity": (9.503, 0.065)},
    "real_length": {"top1": (0.457, 0.002), "top2": (0.639, 0.003), "top3": (0.740, 0.003), "fid": (1.067, 0.002),
                    "mm_dist": (3.340, 0.008), "diversity": (9.188, 0.002), "multimodality": (2.090, 0.083)},
    "full": {"top1": (0.455, 0.003), "top2": (0.636, 0.003), "top3": (0.736, 0.002), "fid": (1.087, 0.021),
             "mm_dist": (3.347, 0.008), "diversity": (9.175, 0.083), "multimodality": (2.219, 0.074)},
}


def paper_value(variant: str, metric: str) -> tuple[float, float] | None:
    """The paper's (mean, half-width) for a registered variant and metric, or None if it has none."""
    for table in (PAPER_TABLE4, PAPER_TABLE2):
        if metric in table.get(variant, {}):
            return table[variant][metric]
    return None


__all__ = ["Variant", "VARIANTS", "REFERENCE", "get_variant", "PAPER_TABLE4", "PAPER_TABLE2", "paper_value"]
