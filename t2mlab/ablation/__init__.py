"""The ablation workbench: grid specs, the registered variants, the runner and its report (paper Table 4).

- ``registry``: the variants of Table 4 (and "w/ real length") with their overrides, and the
  paper's numbers;
- ``spec``: TOML grid specs (``ablations/*.toml``) parsed and validated;
- ``runner``: the task graph (shared evaluator, stages shared by config hash, cells), local
  workers or submitit, resume after any interruption; ``cli_ablate``;
- ``tables`` and ``report``: Markdown / CSV / LaTeX tables, Bayesian comparisons, figures.
"""

from t2mlab.ablation.registry import PAPER_TABLE2, PAPER_TABLE4, REFERENCE, VARIANTS, Variant, get_variant
from t2mlab.ablation.spec import AblationSpec, SpecVariant, cell_name, load_spec, parse_spec


def __getattr__(name):
    # the runner and the report import torch and matplotlib: load them on first use
    lazy = {"run_ablation": "runner", "cli_ablate": "runner", "make_plan": "runner", "write_report": "report"}
    if name in lazy:
        import importlib

        return getattr(importlib.import_module(f"t2mlab.ablation.{lazy[name]}"), name)
    raise AttributeError(name)


__all__ = ["VARIANTS", "Variant", "REFERENCE", "get_variant", "PAPER_TABLE4", "PAPER_TABLE2", "AblationSpec",
           "SpecVariant", "load_spec", "parse_spec", "cell_name", "run_ablation", "cli_ablate", "make_plan",
           "write_report"]
