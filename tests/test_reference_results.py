"""The committed reference run of ablations/table4.toml: complete, in step with its spec and the README."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from t2mlab.ablation import load_spec
from t2mlab.ablation.tables import markdown_table, table_rows

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "ablations" / "table4.toml"
RESULTS = ROOT / "ablations" / "results" / "table4"


@pytest.fixture(scope="module")
def spec():
    return load_spec(SPEC)


@pytest.fixture(scope="module")
def summary():
    return json.loads((RESULTS / "summary.json").read_text())


def test_every_cell_of_the_spec_is_committed_with_its_replications(spec):
    for variant, seed in spec.cells():
        cell = json.loads((RESULTS / "cells" / f"{variant}-seed{seed}.json").read_text())
        assert cell["variant"] == variant and cell["seed"] == seed
        assert len({r["replication"] for r in cell["records"]}) == spec.replications
    records = [json.loads(line) for line in (RESULTS / "records.jsonl").read_text().splitlines() if line]
    assert {(r["variant"], r["seed"]) for r in records if r["variant"] in spec.variant_names} == set(spec.cells())
    for name in ("report.md", "table.md", "table.csv", "table.tex", "bayes.json", "metrics.png", "posteriors.png",
                 "length_all.png", "provenance.json"):
        assert (RESULTS / name).is_file(), name


def test_the_committed_table_is_the_one_the_summary_gives(spec, summary):
    labels = {v.name: v.label for v in spec.variants}
    rows = table_rows(summary, spec.variant_names, labels)
    body = [line for line in markdown_table(rows, "").splitlines() if line.startswith("| ")]
    committed = (RESULTS / "table.md").read_text()
    assert len(body) >= len(spec.variant_names) + 2  # header, real motions and one row per variant
    for line in body:
        assert line in committed


def test_the_readme_quotes_the_reference_run(summary):
    readme = (ROOT / "README.md").read_text()
    for variant in ("full", "wo_snc", "wo_att", "wo_pos", "wo_poe", "real_length"):
        row = next(r for r in summary if r["variant"] == variant and r["metric"] == "top1")
        assert f"{row['mean']:.3f} ± {row['ci95']:.3f}" in readme, variant
