"""Ablation grid specs: a TOML file naming data, preset, variants, seeds and replications.

A spec (``ablations/*.toml``) is the whole description of a grid; a cell is one
(variant, training seed) pair, evaluated with ``replications`` replications of the
protocol (paper §5.1.1). Layout::

    name = "table4"                  # used in titles; default: the file's stem
    description = "..."
    preset = "lab"                   # smoke | lab | paper (t2mlab.config presets)
    overrides = ["train.device=cpu"] # dotted config overrides common to every variant
    training_seeds = [0]             # one trained model per variant and seed
    replications = 20                # evaluation replications per cell
    eval_seed = 0                    # the protocol's seed (the same for every cell: common random numbers)
    workers = 2                      # parallel local workers (the CLI's --workers wins; default 1 on <= 2 cores)
    reference = "full"               # the variant every other one is compared with
    out = "results/table4"           # results folder, relative to the spec file
    work = ""                        # trained stages and run folders ("" = $T2MLAB_CACHE/ablation)
    variants = ["full", "wo_snc",    # registered variants by name, and new ones as tables
                {name = "z64", label = "z = 64", overrides = ["vae.z_dim=64"]}]
    # (top-level keys come before the first [section], as TOML reads them)

    [data]                           # the embedded corpus (default) or a HumanML3D-layout folder
    motions = 3000                   # embedded corpus size (leave out for the default size)
    seed = 0
    # path = "/data/HumanML3D"       # instead of the embedded corpus

    [protocol]                       # t2mlab.eval.protocol.evaluate sizes (official defaults)
    batch_size = 32
    mm_num_samples = 100
    mm_num_repeats = 30

    [bayes]                          # emcee settings of the comparisons (t2mlab.eval.stats)
    n_steps = 4000

    [plots]
    length_captions = 4              # test captions whose text2length distribution is plotted
    dpi = 110                        # resolution of the PNG figures

    [slurm]                          # submitit parameters for --executor slurm
    slurm_partition = "gpu"
    timeout_min = 600


A new variant has a name, a label (unique in the grid) and overrides. A registered name
(``full``, ``wo_snc``, ... in ``ablation.registry``) takes no overrides: the report sets it
beside the paper's figures, so a changed one needs a name of its own. A variant's overrides may
not set ``data.*`` (every cell is evaluated on the same test set) or ``evaluator.*`` and
``train.evaluator_max_steps`` (every cell is scored by the one evaluator built from the common
settings): put those in the common ``overrides``.

Every mistake (unknown key, unknown variant, bad override, bad value) is a ``T2MLabError``
naming the file and the fix.
"""

from __future__ import annotations

import hashlib
import json
import re
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from t2mlab.ablation.registry import VARIANTS
from t2mlab.config import PRESETS, RunConfig, apply_overrides, preset, to_dict
from t2mlab.errors import T2MLabError

TOP_KEYS = {"name", "description", "preset", "overrides", "training_seeds", "replications", "eval_seed", "workers",
            "reference", "out", "work", "data", "protocol", "bayes", "plots", "variants", "slurm"}
DATA_KEYS = {"motions", "seed", "path"}
PROTOCOL_KEYS = {"batch_size": 32, "mm_num_samples": 100, "mm_num_repeats": 30, "mm_times": 10,
                 "diversity_times": 300}
BAYES_KEYS = {"n_walkers": 32, "n_steps": 4000, "burn_in": 500, "seed": 0}
PLOTS_KEYS = {"length_captions": 4, "dpi": 110}
VARIANT_KEYS = {"name", "label", "overrides"}
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
# keys the spec sets in its own way, never through overrides
_RESERVED = {"train.seed": "list the seeds in training_seeds", "data.path": "give the folder as [data] path",
             "preset": "set the top-level preset key"}
# what every cell of a grid shares, so a variant may not set it: config sections, and single keys
_SHARED_SECTIONS = {"data": "every cell is evaluated on the same test set",
                    "evaluator": "every cell is scored by the one evaluator built from the common settings"}
_SHARED_KEYS = {"train.evaluator_max_steps": _SHARED_SECTIONS["evaluator"]}


@dataclass(frozen=True)
class SpecVariant:
    """A row of the grid: a file-safe name, a label for tables and its config overrides."""

    name: str
    label: str
    overrides: tuple[str, ...]
    registered: bool


@dataclass(frozen=True)
class AblationSpec:
    """A parsed, validated ablation grid (``load_spec``)."""

    name: str
    preset: str
    variants: tuple[SpecVariant, ...]
    training_seeds: tuple[int, ...] = (0,)
    replications: int = 20
    eval_seed: int = 0
    workers: int | None = None
    reference: str = "full"
    overrides: tuple[str, ...] = ()
    description: str = ""
    data_motions: int | None = None
    data_seed: int = 0
    data_path: str | None = None
    protocol: dict = field(default_factory=lambda: dict(PROTOCOL_KEYS))
    bayes: dict = field(default_factory=lambda: dict(BAYES_KEYS))
    plots: dict = field(default_factory=lambda: dict(PLOTS_KEYS))
    out: Path = Path("results")
    work: Path | None = None
    source: Path | None = None
    slurm: dict = field(default_factory=dict)

    # --------------------------------------------------------------------------- configs
    def base_config(self) -> RunConfig:
        """The preset with the common overrides: what the shared evaluator is built from."""
        return preset(self.preset, list(self.overrides))

    def variant(self, name: str) -> SpecVariant:
        for v in self.variants:
            if v.name == name:
                return v
        raise T2MLabError(f"the spec has no variant {name!r}; its variants are {', '.join(self.variant_names)}.")

    @property
    def variant_names(self) -> list[str]:
        return [v.name for v in self.variants]

    def cell_config(self, variant: str, seed: int) -> RunConfig:
        """The run config of one cell: preset, common overrides, the variant's, then the seed."""
        v = self.variant(variant)
        return preset(self.preset, [*self.overrides, *v.overrides, f"train.seed={int(seed)}"])

    def cells(self) -> list[tuple[str, int]]:
        """Every (variant, training seed) pair, variants in spec order."""
        return [(v.name, s) for v in self.variants for s in self.training_seeds]

    def eval_options(self) -> dict:
        """Keyword arguments of ``t2mlab.eval.protocol.evaluate`` fixed by the spec."""
        return {"replications": self.replications, "seed": self.eval_seed, **self.protocol}

    def to_dict(self) -> dict:
        d = asdict(self)
        d["out"], d["work"] = str(self.out), None if self.work is None else str(self.work)
        d["source"] = None if self.source is None else str(self.source)
        return d

    def spec_hash(self) -> str:
        """Names what the grid computes (not where it writes)."""
        d = self.to_dict()
        for k in ("out", "work", "source", "workers", "description"):
            d.pop(k, None)
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:12]


# ------------------------------------------------------------------------------ parsing
def _fail(where: str, msg: str) -> T2MLabError:
    return T2MLabError(f"{where}: {msg}")


def _check_keys(where: str, table: Any, allowed, what: str) -> dict:
    if not isinstance(table, dict):
        raise _fail(where, f"{what} must be a table (a [section] or {{...}}), got {table!r}.")
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise _fail(where, f"unknown key {unknown[0]!r} in {what}; valid keys are {', '.join(sorted(allowed))}.")
    return table


def _int(where: str, key: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise _fail(where, f"{key} must be an integer of at least {low}, got {value!r}.")
    return value


def _str_list(where: str, key: str, value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
        raise _fail(where, f"{key} must be a list of strings like [\"vae.z_dim=64\"], got {value!r}.")
    for item in value:
        k = item.split("=", 1)[0].strip()
        if k in _RESERVED:
            raise _fail(where, f"{key} may not set {k} ({_RESERVED[k]}).")
    return tuple(value)


def _variants(where: str, raw: Any) -> tuple[SpecVariant, ...]:
    if not isinstance(raw, list) or not raw:
        raise _fail(where, "variants must be a non-empty list of registered names (\"full\", \"wo_snc\" ...) "
                           "or [[variants]] tables.")
    out, seen = [], set()
    for i, item in enumerate(raw):
        item = {"name": item} if isinstance(item, str) else item
        _check_keys(where, item, VARIANT_KEYS, f"variant {i + 1}")
        name = item.get("name")
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise _fail(where, f"variant {i + 1} needs a name of letters, digits, '_', '-' or '.', got {name!r}.")
        if name in seen:
            raise _fail(where, f"variant {name!r} appears twice; give each row its own name.")
        seen.add(name)
        extra = _str_list(where, f"variant {name!r} overrides", item.get("overrides", []))
        keys = [o.split("=", 1)[0].strip() for o in extra]
        twice = sorted({k for k in keys if keys.count(k) > 1})
        if twice:
            raise _fail(where, f"variant {name!r} sets {twice[0]} twice; keep one value.")
        for key in keys:
            why = _SHARED_KEYS.get(key) or _SHARED_SECTIONS.get(key.split(".", 1)[0])
            if why:
                raise _fail(where, f"variant {name!r} may not set {key} ({why}); put it in the common overrides.")
        label = item.get("label")
        if label is not None and (not isinstance(label, str) or not label.strip()):
            raise _fail(where, f"variant {name!r} label must be a non-empty string, got {label!r}.")
        if name in VARIANTS:
            reg = VARIANTS[name]
            if extra:
                raise _fail(where, f"variant {name!r} is registered ({', '.join(reg.overrides) or 'the paper model'}) "
                                   "and the report sets it beside the paper's figures, so it takes no overrides; give "
                                   f"your variant a name of its own, e.g. {name + '_2'!r}.")
            out.append(SpecVariant(name, label or reg.label, reg.overrides, True))
        elif "overrides" not in item:
            raise _fail(where, f"unknown variant {name!r}; registered variants are {', '.join(VARIANTS)}, "
                               "or give a new variant its own overrides (and a label).")
        else:
            out.append(SpecVariant(name, label or name, extra, False))
    labels: dict[str, str] = {}
    for v in out:  # tables and figures tell rows apart by their labels
        key = v.label.strip().casefold()
        if key == "real motions":
            raise _fail(where, f"variant {v.name!r} has the label {v.label!r}, which names the real motions' row; "
                               "give it another label.")
        if key in labels:
            raise _fail(where, f"variants {labels[key]!r} and {v.name!r} have the same label {v.label!r}; give each "
                               "its own label.")
        labels[key] = v.name
    return tuple(out)


def parse_spec(raw: dict, source: str | Path | None = None) -> AblationSpec:
    """Validate a spec dictionary (as ``tomllib`` reads it) and build the ``AblationSpec``."""
    where = str(source) if source is not None else "ablation spec"
    _check_keys(where, raw, TOP_KEYS, "the spec")
    base = Path(source).resolve().parent if source is not None else Path.cwd()
    stem = Path(source).stem if source is not None else "ablation"
    name = raw.get("name", stem)
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise _fail(where, f"name must be letters, digits, '_', '-' or '.', got {name!r}.")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise _fail(where, "description must be a string.")
    preset_name = raw.get("preset", "lab")
    if preset_name not in PRESETS:
        raise _fail(where, f"unknown preset {preset_name!r}; choose one of {', '.join(PRESETS)}.")
    overrides = _str_list(where, "overrides", raw.get("overrides", []))
    if "variants" not in raw:
        raise _fail(where, "the spec has no variants; add variants = [\"full\", \"wo_snc\", ...].")
    variants = _variants(where, raw["variants"])

    seeds = raw.get("training_seeds", [0])
    if not isinstance(seeds, list) or not seeds:
        raise _fail(where, f"training_seeds must be a non-empty list of integers like [0, 1, 2], got {seeds!r}.")
    seeds = tuple(_int(where, "each training seed", s, 0) for s in seeds)
    if len(set(seeds)) != len(seeds):
        raise _fail(where, f"training_seeds {list(seeds)} repeats a seed; list each seed once.")
    replications = _int(where, "replications", raw.get("replications", 20), 1)
    eval_seed = _int(where, "eval_seed", raw.get("eval_seed", 0), 0)
    big = [s for s in (*seeds, eval_seed) if s >= 2**32]
    if big:  # the RNG streams take 32-bit words of a seed: a larger one would alias a smaller one
        raise _fail(where, f"seeds must be below 2**32, got {big[0]}; pick smaller training_seeds / eval_seed.")
    workers = _int(where, "workers", raw["workers"], 1) if "workers" in raw else None
    reference = raw.get("reference", "full")
    if reference not in [v.name for v in variants]:
        raise _fail(where, f"reference {reference!r} is not one of the spec's variants "
                           f"({', '.join(v.name for v in variants)}); add it or set reference to one of them.")

    data = _check_keys(where, raw.get("data", {}), DATA_KEYS, "[data]")
    path = data.get("path")
    if path is not None:
        if not isinstance(path, str) or not path:
            raise _fail(where, "[data] path must be a non-empty string naming a HumanML3D-layout folder.")
        if "motions" in data:
            raise _fail(where, "[data] gives both path and motions; motions is the embedded corpus size, drop one.")
        path = str((base / path).resolve()) if not Path(path).is_absolute() else path
    motions = data.get("motions")
    if motions is not None:
        from t2mlab.data.synthetic.corpus import MAX_MOTIONS

        motions = _int(where, "[data] motions", motions, 20)  # generate_corpus's bounds
        if motions > MAX_MOTIONS:
            raise _fail(where, f"[data] motions must be at most {MAX_MOTIONS}, got {motions}.")
    data_seed = _int(where, "[data] seed", data.get("seed", 0), 0)

    def numbers(section: str, defaults: dict, low: int) -> dict:
        table = _check_keys(where, raw.get(section, {}), defaults, f"[{section}]")
        return {k: _int(where, f"[{section}] {k}", table.get(k, d), 0 if k in ("seed", "length_captions") else low)
                for k, d in defaults.items()}

    protocol = numbers("protocol", PROTOCOL_KEYS, 1)
    bayes = numbers("bayes", BAYES_KEYS, 1)
    _check_bayes(where, bayes)
    plots = numbers("plots", PLOTS_KEYS, 10)
    slurm = raw.get("slurm", {})
    if not isinstance(slurm, dict) or not all(isinstance(v, (str, int, float, bool)) for v in slurm.values()):
        raise _fail(where, "[slurm] must be a table of submitit parameters such as slurm_partition = \"gpu\" "
                           "or timeout_min = 600.")
    for key in ("out", "work"):
        if key in raw and not isinstance(raw[key], str):
            raise _fail(where, f"{key} must be a string (a folder, relative to the spec file).")
    out = base / raw.get("out", f"results/{name}")
    work = base / raw["work"] if raw.get("work") else None

    spec = AblationSpec(name=name, preset=preset_name, variants=variants, training_seeds=seeds,
                        replications=replications, eval_seed=eval_seed, workers=workers, reference=reference,
                        overrides=overrides, description=description, data_motions=motions, data_seed=data_seed,
                        data_path=path, protocol=protocol, bayes=bayes, plots=plots, out=out, work=work,
                        source=None if source is None else Path(source).resolve(), slurm=dict(slurm))
    # every override is checked now, not hours into the run
    try:
        apply_overrides(preset(preset_name), list(overrides))
    except T2MLabError as err:
        raise _fail(where, f"common overrides: {err}") from None
    same_as: dict[str, str] = {}
    for v in variants:
        try:
            cfg = spec.cell_config(v.name, seeds[0])
        except T2MLabError as err:
            raise _fail(where, f"variant {v.name!r}: {err}") from None
        h = _what_a_cell_computes(cfg)
        if h in same_as:  # the same model trained and scored twice: identical numbers, not a comparison
            raise _fail(where, f"variants {same_as[h]!r} and {v.name!r} train and evaluate the same model (what "
                               "differs between their configs, with the common overrides applied, changes no "
                               "training stage and no generation setting); remove one, or give a new variant "
                               "overrides that change the model.")
        same_as[h] = v.name
    _check_data(where, spec)
    return spec


def cell_stages(cfg: RunConfig) -> list[str]:
    """The training stages a cell with config ``cfg`` uses, in pipeline order: the autoencoder only
    with snippet codes, text2length only when the cell samples lengths, the VAE always."""
    return ((["autoencoder"] if cfg.vae.snippets else []) + (["length"] if cfg.generate.length_estimator else [])
            + ["vae"])


def _what_a_cell_computes(cfg: RunConfig) -> tuple:
    """What a cell's numbers depend on besides the shared data and evaluator: the hashes of the
    training stages it uses (``train.runner.stage_hashes``) and its generation settings. Settings
    that change neither (``train.log_every``, ``train.threads``, ...) are not in it."""
    from t2mlab.train.runner import stage_hashes

    hashes = stage_hashes(cfg, "the grid's data")
    return tuple((s, hashes[s]) for s in cell_stages(cfg)) + (json.dumps(to_dict(cfg)["generate"], sort_keys=True),)


def _check_bayes(where: str, bayes: dict) -> None:
    """The [bayes] settings as ``stats.SamplerSettings`` will take them (read when the report is written)."""
    from t2mlab.eval.stats import SamplerSettings

    try:
        SamplerSettings(n_walkers=bayes["n_walkers"], n_steps=bayes["n_steps"], burn_in=bayes["burn_in"])
    except T2MLabError as err:  # its messages name the setting and the fix
        raise _fail(where, f"[bayes] {err}") from None


def dataset_mismatch(spec: AblationSpec, folder=None) -> str | None:
    """Why the spec's ``data.dataset`` does not fit its data, or None: the embedded corpus is in
    HumanML3D's (t2m) format, and a ``[data] path`` holds the dataset its Mean.npy's size says
    (``folder``: that folder, already opened)."""
    from t2mlab.data.humanml3d import HumanML3DFolder

    dataset = spec.base_config().data.dataset
    if spec.data_path is None:
        if dataset == "t2m":
            return None
        return (f"the spec's config has data.dataset={dataset}, but without a [data] path it uses the embedded "
                "corpus, which is in HumanML3D's (t2m) format; remove data.dataset from its overrides, or give "
                f"[data] path = a {dataset} folder.")
    found = (folder if folder is not None else HumanML3DFolder(spec.data_path)).dataset
    if found == dataset:
        return None
    return (f"the spec's config has data.dataset={dataset}, but its [data] path {spec.data_path} holds {found} "
            f"motions; put \"data.dataset={found}\" in the spec's overrides, or point [data] path at a {dataset} "
            "folder.")


def _check_data(where: str, spec: AblationSpec) -> None:
    """The data against the spec, before any work: a [data] path must be a dataset of the
    preset's kind, and the test split must be large enough for every [protocol] size."""
    from t2mlab.data.humanml3d import HumanML3DFolder
    from t2mlab.data.items import items_for
    from t2mlab.data.synthetic.corpus import DEFAULT_MOTIONS, SYNTH_RECORD
    from t2mlab.eval.protocol import check_protocol_sizes, synth_test_items

    p = spec.protocol
    sizes = dict(pool=p["batch_size"], mm_n=p["mm_num_samples"], mm_k=p["mm_num_repeats"],
                 diversity_times=p["diversity_times"], mm_times=p["mm_times"], spec=True)
    if spec.data_path is None:  # the embedded corpus: its test split follows from its size
        if (mismatch := dataset_mismatch(spec)) is not None:
            raise _fail(where, f"[data]: {mismatch}")
        motions = DEFAULT_MOTIONS if spec.data_motions is None else spec.data_motions
        n, what = synth_test_items(motions), f"the embedded corpus of {motions} motions"
    else:
        d = spec.base_config().data
        try:
            folder = HumanML3DFolder(spec.data_path)
            if (mismatch := dataset_mismatch(spec, folder)) is not None:
                raise T2MLabError(mismatch)
            n = len(items_for(folder, "test", d))
        except T2MLabError as err:
            raise _fail(where, f"[data] path: {err}") from None
        what = spec.data_path
    try:
        # a data synth folder (its synth.json) can grow by synthesising more motions, as evaluate says
        synthetic = spec.data_path is None or (Path(spec.data_path) / SYNTH_RECORD).is_file()
        check_protocol_sizes(n, what, **sizes, synthetic=synthetic)
    except T2MLabError as err:
        raise _fail(where, f"[protocol]: {err}") from None


def load_spec(path: str | Path) -> AblationSpec:
    """Read and validate an ablation spec TOML file."""
    path = Path(path)
    if path.is_dir():
        raise T2MLabError(f"ablation spec {path} is a folder, not a spec file; pass a .toml file such as "
                          "ablations/quick.toml.")
    if not path.is_file():
        raise T2MLabError(f"ablation spec {path} does not exist; pass a file such as ablations/quick.toml.")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))  # TOML is UTF-8 by definition
    except UnicodeDecodeError:
        raise T2MLabError(f"ablation spec {path} is not UTF-8 text (a binary file, or another encoding); save it as "
                          "UTF-8 text, see ablations/quick.toml for the format.") from None
    except tomllib.TOMLDecodeError as err:
        raise T2MLabError(f"{path} is not valid TOML ({err}); fix the file.") from None
    return parse_spec(raw, path)


def cell_name(variant: str, seed: int) -> str:
    """The file-safe name of a cell, used for its result file and run folder."""
    return f"{variant}-seed{int(seed)}"


__all__ = ["AblationSpec", "SpecVariant", "load_spec", "parse_spec", "cell_name", "cell_stages"]
