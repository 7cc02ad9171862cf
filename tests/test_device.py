"""Every stage on a chosen device: CPU always, CUDA where the machine has it (skipped otherwise).

The same test body runs on both, so on a CPU-only machine its logic is exercised and on a GPU
it checks what the project promises there: training, generation (float32 and bf16) and the
evaluation protocol run on the device, and a run trained on it loads and generates on the CPU.
"""

import math

import numpy as np
import pytest
import torch

from t2mlab.config import preset
from t2mlab.data.synthetic import generate_corpus
from t2mlab.eval import protocol as P
from t2mlab.eval.evaluator import train_evaluator
from t2mlab.generate import generate
from t2mlab.train.runner import train_run

DEVICES = ["cpu", pytest.param("cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(),
                                                                reason="no CUDA device on this machine"))]
SMALL = dict(batch_size=4, mm_num_samples=5, mm_num_repeats=4, mm_times=2, diversity_times=5, progress=False)
TEXT = "a person walks forward and waves"


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    return generate_corpus(tmp_path_factory.mktemp("device") / "c", motions=40, seed=0, progress=False)


@pytest.mark.parametrize("device", DEVICES)
def test_train_generate_and_evaluate_on_the_device_and_generate_on_the_cpu(corpus, tmp_path, device):
    run = tmp_path / "run"
    cfg = preset("smoke", [f"train.device={device}"])
    summaries = train_run(cfg, corpus, run, progress=False)
    assert all(math.isfinite(s["final"]["loss"]) for s in summaries.values())
    here = generate(run, TEXT, n=2, seed=3, device=device)
    cpu = generate(run, TEXT, n=2, seed=3, device="cpu")  # checkpoints are saved device-free
    assert list(here.lengths) == list(cpu.lengths)  # lengths are drawn on the CPU generator
    std = np.load(run / "meta" / "std.npy")  # (D,): compare in each feature's own scale
    for a, b in zip(here.features, cpu.features):
        assert np.isfinite(a).all() and a.shape == b.shape
        # GPU rounding differs (cuDNN convolutions may use TF32); 5 % of a feature's std still catches
        # a feature zeroed or swapped on the device, which a plain atol of 1e-2 did not for the small ones
        np.testing.assert_allclose(a / std, b / std, atol=5e-2 if device == "cuda" else 0)
    ev = train_evaluator(cfg, corpus, tmp_path / "evaluators", progress=False)
    result = P.evaluate(run, corpus, ev, replications=2, seed=1, **SMALL)
    assert all(math.isfinite(r["value"]) for r in result.records)


@pytest.mark.parametrize("device", DEVICES)
def test_opt_in_bf16_trains_and_generates_on_the_device(corpus, tmp_path, device):
    run = tmp_path / "bf16"
    cfg = preset("smoke", [f"train.device={device}", "train.precision=bf16"])
    train_run(cfg, corpus, run, progress=False)
    gen = generate(run, TEXT, n=2, length=48, seed=0, device=device)
    assert all(f.dtype == np.float32 and np.isfinite(f).all() for f in gen.features)
