"""The SLURM code path (``--executor slurm``) run through submitit's local executor: every task is
a submitit job, and the cells come out identical to the in-process runner's."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import pytest

from t2mlab.ablation import load_spec
from t2mlab.ablation.report import collect_records
from t2mlab.ablation.runner import make_plan, run_ablation
from t2mlab.errors import T2MLabError

pytest.importorskip("submitit")
SMOKE = Path(__file__).resolve().parents[1] / "ablations" / "smoke.toml"


def _small_spec():
    spec = load_spec(SMOKE)  # two rows (one shared VAE) and 2 replications keep the jobs few
    rows = tuple(v for v in spec.variants if v.name in ("full", "real_length"))
    return dataclasses.replace(spec, variants=rows, replications=2)


def _values(plan):
    records, _ = collect_records(plan)
    return sorted((r["variant"], r["replication"], r["metric"], r["value"]) for r in records)


@pytest.mark.slow
def test_submitit_jobs_give_the_same_cells_as_the_local_runner(tmp_path, monkeypatch):
    monkeypatch.setenv("T2MLAB_CACHE", str(tmp_path / "cache"))
    spec = _small_spec()
    local = run_ablation(spec, out=tmp_path / "local", work=tmp_path / "wl", workers=1, threads=1,
                         progress=False, report=False)
    assert not local.failed
    sub = run_ablation(spec, out=tmp_path / "sub", work=tmp_path / "ws", executor="submitit-local", threads=1,
                       progress=False, report=False, poll=0.1)
    assert not sub.failed, sub.failed
    # the evaluator was cached by the first run; every other task ran as a job
    assert sorted(sub.ran) == sorted(k for k in local.ran if k != "evaluator")
    job_dirs = [p for p in (tmp_path / "sub" / "submitit").iterdir() if p.is_dir() and p.name.isdigit()]
    assert len(job_dirs) == len(sub.ran)
    assert all(any(p.name.endswith("_result.pkl") for p in d.iterdir()) for d in job_dirs)
    assert _values(make_plan(spec, out=tmp_path / "sub", work=tmp_path / "ws")) == \
        _values(make_plan(spec, out=tmp_path / "local", work=tmp_path / "wl"))
    # a finished grid submits nothing: --executor slurm rewrites the report even where there is no sbatch
    again = run_ablation(spec, out=tmp_path / "local", work=tmp_path / "wl", executor="slurm", progress=False)
    assert again.ran == [] and not again.failed and not (tmp_path / "local" / "submitit").exists()
    assert again.report and (tmp_path / "local" / "report.md").is_file()
    assert "nothing to submit to slurm" in (tmp_path / "local" / "runner.log").read_text()


@pytest.mark.skipif(shutil.which("sbatch") is not None, reason="this machine has SLURM")
def test_slurm_executor_without_slurm_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("T2MLAB_CACHE", str(tmp_path / "cache"))
    with pytest.raises(T2MLabError, match="needs SLURM's sbatch"):
        run_ablation(_small_spec(), out=tmp_path / "o", work=tmp_path / "w", executor="slurm", progress=False)
