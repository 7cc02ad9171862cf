"""Shared test fixtures.

The real HumanML3D fixture lives beside the checkout in ``../shared/fixtures/``; tests that
need it skip, with a reason, when it is absent. It is never copied into the project.
"""

import os

# One BLAS/OpenMP thread for the whole test session, set before numpy loads its BLAS: floating-point
# sums then do not depend on the core count, so an in-process result equals a subprocess's
# (the ablation kill test compares the two) and every number is the same on every machine.
os.environ["OMP_NUM_THREADS"] = "1"

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from t2mlab.models import precision  # noqa: E402

# The opt-in bf16 tests run on CPUs without bf16 units too, where precision_context warns once
# per process that bf16 is emulated; that warning has its own test (test_bench.py), so it is
# marked as already given here instead of surfacing in whichever bf16 test runs first.
precision._warned["emulated_bf16"] = True

ROOT = Path(__file__).resolve().parents[1]
SHARED_FIXTURES = ROOT.parent / "shared" / "fixtures"


def _fixture_folder(name: str) -> Path:
    folder = SHARED_FIXTURES / name
    if not folder.is_dir():
        pytest.skip(f"real-data fixture {folder} is absent (it sits beside the checkout in ../shared)")
    return folder


@pytest.fixture(scope="session")
def hml3d_fixture() -> Path:
    """Folder with one real HumanML3D clip (012314), Mean/Std and the target offsets."""
    return _fixture_folder("humanml3d")


@pytest.fixture(scope="session")
def official_vocab_fixture() -> Path:
    """Folder with the official ``our_vab_words.pkl`` / ``our_vab_idx.pkl`` (no vectors)."""
    return _fixture_folder("official_vocab")


@pytest.fixture(scope="session")
def smoke_protocol_setup(tmp_path_factory) -> dict:
    """A 40-motion embedded corpus (a 12-item test split), one smoke run trained on it and the
    smoke evaluator, shared read-only by the protocol tests: ``{"corpus", "run", "ev", "root"}``
    (``root`` is a scratch folder of the session's)."""
    from t2mlab.config import preset
    from t2mlab.data.synthetic import generate_corpus
    from t2mlab.eval.evaluator import train_evaluator
    from t2mlab.train.runner import train_run

    root = tmp_path_factory.mktemp("protocol")
    corpus = generate_corpus(root / "corpus", motions=40, seed=0, progress=False)
    cfg = preset("smoke", ["train.device=cpu"])
    train_run(cfg, corpus, root / "run", progress=False)
    ev = train_evaluator(cfg, corpus, root / "evaluators", progress=False)
    return {"corpus": corpus, "run": root / "run", "ev": ev, "root": root}


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


def pytest_configure(config):
    """Tests use one torch thread: smoke-size models run fastest so, and results do not depend on the core count."""
    import torch

    torch.set_num_threads(int(os.environ.get("T2MLAB_TEST_THREADS", "1")))
