"""Wiring of the evaluation protocol, checked with controlled embeddings (official-t2m-code.md §10, §11).

- ``_matching_row`` pairs text i with motion i of the same rows: identical embeddings give
  top-1 = 1 and MultiModal distance 0; a known set of misses gives known hit rates.
- A replication scores each generated motion against the caption it was generated for,
  builds MultiModality from distinct samples of the same text, and (length protocol
  "estimated") draws a NEW length for every MultiModality repeat (§10: "each with a newly
  sampled length"), while "real" reuses the item's ground-truth length every time.

The end-to-end checks run ``evaluate`` on a smoke run whose ``MotionGenerator.generate`` and
``sample_lengths`` and whose evaluator's ``embed_texts`` / ``embed_motions`` are replaced by
stand-ins that record what they were asked and return embeddings chosen by the test.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from t2mlab.eval import metrics as M
from t2mlab.eval import protocol as P

# the test split of a 40-motion corpus has 12 items (as tests/test_protocol.py)
SMALL = dict(batch_size=4, mm_num_samples=5, mm_num_repeats=4, mm_times=2, diversity_times=5, progress=False)
N_TEST = 12
SENTINEL = 1.0e4  # marks a stand-in generated motion (normalised features are never this large)


# ----------------------------------------------------------------------------- _matching_row


def _row(text, motion, pool=4, seed=0):
    gt = M.activation_statistics(motion)
    return P._matching_row(text, motion, gt, pool, 5, np.random.default_rng(seed))


def test_matching_row_with_texts_equal_to_their_motions_scores_perfectly():
    motion = 3.0 * np.eye(N_TEST)  # (12, 12): distinct, exactly representable
    for seed in range(3):  # whatever the shuffle of the pools
        row = _row(motion.copy(), motion, seed=seed)
        assert (row["top1"], row["top2"], row["top3"]) == (1.0, 1.0, 1.0)
        assert row["mm_dist"] == pytest.approx(0.0, abs=1e-9)
        assert row["fid"] == pytest.approx(0.0, abs=1e-4)  # the same rows as the reference


def test_matching_row_with_known_misses_gives_known_hit_rates_and_distance():
    motion = 3.0 * np.eye(N_TEST)
    text = motion.copy()
    miss = np.array([1, 4, 7, 10])
    # a missed text points away from its own motion: distance 6 to it, 3 sqrt(2) to every other,
    # so its motion ranks last of the pool of 4 (outside the top 3)
    text[miss] = -motion[miss]
    for seed in range(3):
        row = _row(text, motion, seed=seed)
        assert (row["top1"], row["top2"], row["top3"]) == pytest.approx((8 / 12,) * 3)
        assert row["mm_dist"] == pytest.approx(6.0 * len(miss) / N_TEST)


def test_matching_row_pairs_rows_not_a_shifted_pool():
    rng = np.random.default_rng(1)
    motion = rng.standard_normal((N_TEST, 6))
    text = motion + 0.01 * rng.standard_normal((N_TEST, 6))  # every text right beside its own motion
    row = _row(text, motion)
    assert row["top1"] == 1.0
    assert row["mm_dist"] == pytest.approx(np.linalg.norm(text - motion, axis=1).mean(), rel=1e-6)


# ----------------------------------------------------------------------------- a replication


@pytest.fixture(scope="module")
def setup(smoke_protocol_setup):
    return smoke_protocol_setup  # conftest: the 40-motion corpus, a smoke run, the smoke evaluator


def _caption_key(word_emb, pos_onehot, cap_len) -> str:
    """The identity of one encoded caption row (the generation pass's rows carry their row number)."""
    h = hashlib.sha256(np.ascontiguousarray(np.asarray(word_emb, np.float32)).tobytes())
    h.update(np.ascontiguousarray(np.asarray(pos_onehot, np.float32)).tobytes())
    h.update(str(int(cap_len)).encode())
    return h.hexdigest()


class _Controlled:
    """Stand-ins for the generator and the evaluator's encoders, recording every call.

    A caption's text embedding is a fixed random vector of its caption (norm ~ 28); a generated
    sample's embedding is its caption's vector plus a small noise of its own (norm ~ 0.3), so
    every sample sits beside its caption and far from the others, and no two samples are equal.
    """

    def __init__(self, gen, ev, monkeypatch):
        self.gen, self.ev, self.H = gen, ev, ev.coemb
        self.samples = []  # per generated row: {"key", "m_len"}
        self.drawn = []  # every length sample_lengths returned, in order
        real_embed_motions = ev.embed_motions
        T, D = gen.cfg.data.max_motion_length, gen.cfg.data.dim_pose
        unit = gen.cfg.data.unit_length

        def text_vec(key):
            return 10.0 * np.random.default_rng(int(key[:15], 16)).standard_normal(self.H)

        def sample_lengths(word_emb, pos_onehot, cap_len, generator):
            # a new length for every row ever drawn: 40, 44, ... (all distinct within a replication)
            k = len(self.drawn) + np.arange(len(cap_len))
            lens = (10 + k % 40) * unit
            self.drawn.extend(int(x) for x in lens)
            return lens.astype(np.int64)

        def generate(word_emb, pos_onehot, cap_len, m_lens, generator):
            out = np.zeros((len(cap_len), T, D), np.float32)
            for b in range(len(cap_len)):
                out[b, 0, 0] = SENTINEL + len(self.samples)  # the sample's id travels in the motion
                self.samples.append({"key": _caption_key(word_emb[b], pos_onehot[b], cap_len[b]),
                                     "m_len": int(m_lens[b])})
            return out

        def embed_texts(word_emb, pos_onehot, cap_len, **kw):
            return np.stack([text_vec(_caption_key(w, p, c)) for w, p, c in
                             zip(np.asarray(word_emb), np.asarray(pos_onehot), np.asarray(cap_len))]).astype(np.float32)

        def embed_motions(motion, m_lens, **kw):
            first = np.asarray(motion)[:, 0, 0]
            if not np.any(first >= SENTINEL):  # real motions (the ground-truth passes)
                return real_embed_motions(motion, m_lens, **kw)
            assert np.all(first >= SENTINEL), "generated and real motions embedded together"
            out = []
            for sid in (first - SENTINEL).round().astype(int):
                noise = 0.1 * np.random.default_rng([7, int(sid)]).standard_normal(self.H)
                out.append(text_vec(self.samples[sid]["key"]) + noise)
            return np.stack(out).astype(np.float32)

        real_read_pass = P._read_pass

        def read_pass(dataset, epoch, evaluator=None, *args, **kw):
            p = real_read_pass(dataset, epoch, evaluator, *args, **kw)
            if evaluator is None:  # the generation pass: its captions reach the stand-ins only
                # two items may draw the same caption: a row number written into the first word
                # keeps every row's caption distinct
                p.word_emb = p.word_emb.copy()
                p.word_emb[:, 0, 0] = 1000.0 + np.arange(len(p.cap_len))
            return p

        monkeypatch.setattr(P, "_read_pass", read_pass)
        monkeypatch.setattr(gen, "sample_lengths", sample_lengths)
        monkeypatch.setattr(gen, "generate", generate)
        monkeypatch.setattr(ev, "embed_texts", embed_texts)
        monkeypatch.setattr(ev, "embed_motions", embed_motions)

    def evaluate(self, setup, protocol):
        return P.evaluate(self.gen, setup["corpus"], self.ev, replications=1, seed=5, length_protocol=protocol,
                          **SMALL)


def _value(res, model, metric):
    (v,) = [r["value"] for r in res.records if r["model"] == model and r["metric"] == metric]
    return v


@pytest.fixture(scope="module")
def controlled(setup):
    """One replication under each length protocol with the stand-ins: (result, recorder) per protocol."""
    out = {}
    for protocol in ("estimated", "real"):
        with pytest.MonkeyPatch.context() as mp:
            c = _Controlled(P.MotionGenerator.from_run(setup["run"]), setup["ev"], mp)
            res = c.evaluate(setup, protocol)
        out[protocol] = (res, c)
    return out


@pytest.mark.parametrize("protocol", ["estimated", "real"])
def test_each_generated_motion_is_scored_against_its_own_caption(controlled, protocol):
    res, c = controlled[protocol]
    assert res.provenance["models"][c.gen.name]["normalisation_converted"] is False  # the sentinel got through
    main = c.samples[:N_TEST]
    assert len({s["key"] for s in main}) == N_TEST  # every row generated once, each its own caption row
    # every sample sits 0.1 * sqrt(H) from its caption and ~ 40 from every other caption
    assert _value(res, c.gen.name, "top1") == 1.0
    assert _value(res, c.gen.name, "top3") == 1.0
    assert 0.05 < _value(res, c.gen.name, "mm_dist") < 1.0


@pytest.mark.parametrize("protocol", ["estimated", "real"])
def test_multimodality_is_measured_between_distinct_samples_of_the_same_text(controlled, protocol):
    res, c = controlled[protocol]
    K, n = SMALL["mm_num_repeats"], SMALL["mm_num_samples"]
    assert len(c.samples) == N_TEST + (K - 1) * n  # the main pass, then K - 1 more samples of n texts
    main_keys = {s["key"] for s in c.samples[:N_TEST]}
    repeats = c.samples[N_TEST:]
    assert {s["key"] for s in repeats} <= main_keys
    assert len({s["key"] for s in repeats}) == n  # n distinct texts, each generated again K - 1 times
    # samples of one text differ by their own noise only (~ 0.1 sqrt(2H)); one sample repeated would give 0
    mm = _value(res, c.gen.name, "multimodality")
    assert 0.05 < mm < 1.0


def test_estimated_lengths_are_redrawn_for_every_multimodality_repeat(controlled):
    _, c = controlled["estimated"]
    K, n = SMALL["mm_num_repeats"], SMALL["mm_num_samples"]
    # one draw per main-pass item and one per repeat, and each draw is what was generated
    assert len(c.drawn) == N_TEST + (K - 1) * n
    assert sorted(s["m_len"] for s in c.samples) == sorted(c.drawn)
    main = {s["key"]: s["m_len"] for s in c.samples[:N_TEST]}
    by_text: dict[str, list[int]] = {}
    for s in c.samples[N_TEST:]:
        by_text.setdefault(s["key"], []).append(s["m_len"])
    for key, lens in by_text.items():
        # the stand-in never draws a length twice, so a reused length shows as a repeat
        assert len(set(lens)) == K - 1 and main[key] not in lens, (main[key], lens)


def test_real_lengths_are_the_items_ground_truth_length_for_every_repeat(controlled):
    _, c = controlled["real"]
    assert c.drawn == []  # text2length is never asked
    main = {s["key"]: s["m_len"] for s in c.samples[:N_TEST]}
    for s in c.samples[N_TEST:]:
        assert s["m_len"] == main[s["key"]]
