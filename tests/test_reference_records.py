"""The committed Table 4 reference results recompute from their own inputs.

``records.jsonl`` must be exactly the tidy records ``collect_records`` builds from the committed
``cells/*.json``, and ``summary.json`` exactly ``stats.summarize`` over those records with the
keys ``write_report`` passes it. An edited number in any of the three files fails here.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from t2mlab.ablation import load_spec
from t2mlab.ablation.report import collect_records
from t2mlab.ablation.spec import cell_name
from t2mlab.eval.stats import summarize

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "ablations" / "table4.toml"
RESULTS = ROOT / "ablations" / "results" / "table4"
SUMMARY_KEYS = ("variant", "seed", "replication", "metric", "value")  # what write_report gives summarize
FLOATS = ("mean", "ci95")


@pytest.fixture(scope="module")
def spec():
    return load_spec(SPEC)


@pytest.fixture(scope="module")
def committed_records():
    return [json.loads(line) for line in (RESULTS / "records.jsonl").read_text().splitlines() if line.strip()]


@pytest.fixture(scope="module")
def rebuilt(spec):
    """collect_records over the committed cell files, with the plan make_plan would give it
    (cells in spec order, each its RESULTS/cells/<variant>-seed<N>.json); needs no corpus or cache."""
    plan = SimpleNamespace(spec=spec, cells={(v, s): {"file": RESULTS / "cells" / f"{cell_name(v, s)}.json"}
                                              for v, s in spec.cells()})
    return collect_records(plan)


def _key(record: dict) -> str:
    return json.dumps(record, sort_keys=True)


def test_the_committed_cell_files_are_exactly_the_spec_cells(spec):
    on_disk = sorted(p.name for p in (RESULTS / "cells").glob("*.json"))
    assert on_disk == sorted(f"{cell_name(v, s)}.json" for v, s in spec.cells())


def test_records_jsonl_is_exactly_the_records_of_the_cell_files(rebuilt, committed_records):
    records, prov = rebuilt
    assert len(committed_records) == len(records)
    # the same records (content) ...
    missing = sorted(set(map(_key, records)) - set(map(_key, committed_records)))
    extra = sorted(set(map(_key, committed_records)) - set(map(_key, records)))
    assert not missing and not extra, (f"{len(missing)} records of the cells are not in records.jsonl "
                                       f"(first: {missing[:1]}); {len(extra)} are there instead (first: {extra[:1]})")
    assert sorted(map(_key, committed_records)) == sorted(map(_key, records))
    # ... in the order write_report writes them (the real motions of the reference's first cell, then spec order)
    assert committed_records == records
    assert prov["real_rows_identical"]


def _check_rows(got: list[dict], want: list[dict]) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert set(g) == set(w), (g, w)
        for k in g:
            if k in FLOATS and g[k] is not None and w[k] is not None:
                assert g[k] == pytest.approx(w[k], rel=1e-12, abs=1e-15), (g["variant"], g["metric"], k)
            else:
                assert g[k] == w[k], (g["variant"], g["metric"], k)


def test_summary_json_is_summarize_over_the_committed_records(committed_records):
    summary = json.loads((RESULTS / "summary.json").read_text())
    recomputed = summarize([{k: r[k] for k in SUMMARY_KEYS} for r in committed_records])
    _check_rows(recomputed, summary)


def test_summary_json_is_summarize_over_the_records_of_the_cell_files(spec, rebuilt):
    records, _ = rebuilt
    summary = json.loads((RESULTS / "summary.json").read_text())
    _check_rows(summarize([{k: r[k] for k in SUMMARY_KEYS} for r in records]), summary)
    # every variant of the spec and the real motions are summarized
    assert {row["variant"] for row in summary} >= set(spec.variant_names)
