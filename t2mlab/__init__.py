"""t2mlab: a teaching and ablation workbench for T2M (Guo et al., CVPR 2022).

Dimension letters used in every ``Shapes:`` docstring and ``# (...)`` comment:

    B  batch                      T  frames (20 fps; KIT 12.5) S  snippets (T // 4)
    L  caption tokens             D  pose features (263; 251 for KIT)
    J  joints (22; 21 for KIT)    E  word-vector size (300)    P  POS one-hot size (15)
    H  hidden size                C  snippet-code size         Z  latent size
    K  samples per text (MultiModality)  A  attention size (vae.att_dim)
    L' the batch's longest caption        H_text  the text encoder's hidden size (a word feature is 2 H_text)
"""

__version__ = "0.1.0"


def __getattr__(name: str):
    """``t2mlab.generate(run, text, n=3, length=None)`` without importing torch at ``import t2mlab``:
    the ``t2mlab.generate`` module is loaded on first use, and it is callable (``generate.generate``)."""
    if name == "generate":
        import importlib

        return importlib.import_module("t2mlab.generate")
    raise AttributeError(f"module 't2mlab' has no attribute {name!r}")
