"""The T2M networks: official sizes and names, the fast VAE loop's parity with the plain
per-step loop of the official code, the ablation switches, and the small pieces (PE, KL,
attention mask, BiGRU flip, Eq. 2, length sampling, contrastive loss)."""

import itertools
import json
import math
from pathlib import Path

import pytest
import torch

from t2mlab.config import preset
from t2mlab.errors import T2MLabError
from t2mlab.models import (
    AttLayer, PositionalEncoding, autoencoder_loss, build_evaluator,
    build_length_estimator, build_movement_autoencoder, build_temporal_vae, contrastive_loss,
    count_parameters, drop_contacts, kl_divergence, padding_mask, sample_snippet_lengths,
    start_code, vae_losses,
)
from t2mlab.models.text_encoder import TextEncoderBiGRU

torch.set_num_threads(1)
KEYS_JSON = Path(__file__).resolve().parents[1].parent / "shared" / "design" / "official-checkpoint-keys.json"

OFFICIAL_COUNTS = {
    "movement_encoder": 1_842_688, "movement_decoder": 1_657_407, "text_encoder": 3_311_808,
    "attention": 1_573_888, "prior": 8_661_248, "posterior": 9_185_536, "generator": 10_106_368,
    "length_estimator": 4_009_074, "evaluator_text": 4_100_288, "evaluator_motion": 15_747_584,
}


@pytest.fixture(scope="module")
def paper_modules():
    torch.manual_seed(0)
    cfg = preset("paper")
    enc, dec = build_movement_autoencoder(cfg)
    vae = build_temporal_vae(cfg)
    ev_text, ev_motion = build_evaluator(cfg)
    return {"movement_encoder": enc, "movement_decoder": dec, "text_encoder": vae.text_encoder,
            "attention": vae.attention, "prior": vae.prior, "posterior": vae.posterior,
            "generator": vae.generator, "length_estimator": build_length_estimator(cfg),
            "evaluator_text": ev_text, "evaluator_motion": ev_motion}


@pytest.mark.parametrize("name", sorted(OFFICIAL_COUNTS))
def test_paper_size_parameter_counts_equal_official(paper_modules, name):
    assert count_parameters(paper_modules[name]) == OFFICIAL_COUNTS[name]


def test_paper_size_state_dict_names_and_shapes_equal_official_json(paper_modules):
    if not KEYS_JSON.is_file():
        pytest.skip(f"{KEYS_JSON} is absent (it sits beside the checkout in ../shared)")
    spec = json.loads(KEYS_JSON.read_text())["modules"]
    for long_name, body in spec.items():
        name = long_name.split(" ")[0]
        mine = {k: list(v.shape) for k, v in paper_modules[name].state_dict().items()}
        assert mine == body["state_dict"], name
        assert body["parameters"] == OFFICIAL_COUNTS[name]


# ------------------------------------------------------------------ small helpers
def smoke_cfg(*over):
    return preset("smoke", list(over))


def caption_batch(B=3, L=7, E=300, P=15, seed=0, lengths=(7, 4, 5)):
    g = torch.Generator().manual_seed(seed)
    word_emb = torch.randn(B, L, E, generator=g)
    pos = torch.zeros(B, L, P)
    pos[torch.arange(B).unsqueeze(1), torch.arange(L).unsqueeze(0), torch.randint(0, P, (B, L), generator=g)] = 1
    cap_len = torch.tensor(lengths[:B])
    return word_emb, pos, cap_len


def make_vae(*over, seed=0, dtype=torch.float64):
    torch.manual_seed(seed)
    cfg = smoke_cfg(*over)
    vae = build_temporal_vae(cfg).to(dtype)
    with torch.no_grad():
        vae.start_code.normal_()
    return cfg, vae


@pytest.mark.parametrize("teacher_force", [False, True])
@pytest.mark.parametrize("mask", [True, False])
@pytest.mark.parametrize("attention", [True, False])
def test_fast_vae_loop_matches_plain_official_loop_values_and_gradients(teacher_force, mask, attention):
    _assert_fast_loop_is_the_plain_loop([f"vae.attention_mask={mask}", f"vae.attention={attention}"], teacher_force)


@pytest.mark.parametrize("teacher_force", [False, True])
@pytest.mark.parametrize("over", [["vae.snippets=false"], ["vae.tta_encoding=false"], ["text.pos_tags=false"],
                                  ["vae.n_layers_pri=2", "vae.n_layers_pos=2", "vae.n_layers_dec=2"]])
def test_fast_vae_loop_matches_the_plain_loop_for_the_other_switches_and_stacked_grus(over, teacher_force):
    _assert_fast_loop_is_the_plain_loop(over, teacher_force)


def _assert_fast_loop_is_the_plain_loop(over, teacher_force):
    cfg, vae = make_vae(*over)
    attention = cfg.vae.attention
    word_emb, pos, cap_len = (t.double() if t.is_floating_point() else t for t in caption_batch())
    B, S, C = 3, 5, vae.code_dim
    codes = torch.randn(B, S, C, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    m_lens = torch.tensor([20, 24, 36])

    def run(fn):
        vae.zero_grad()
        o = fn(generator=torch.Generator().manual_seed(7))
        loss = o.codes.square().sum() + kl_divergence(o.mu_post, o.logvar_post, o.mu_pri, o.logvar_pri)
        loss.backward()
        return o, {n: p.grad.clone() for n, p in vae.named_parameters() if p.grad is not None}

    fast, g_fast = run(lambda generator: vae(word_emb, pos, cap_len, codes, m_lens, teacher_force, generator))
    ref, g_ref = run(lambda generator: vae.plain_loop(word_emb, pos, cap_len, m_lens, codes=codes,
                                                         teacher_force=teacher_force, generator=generator))
    for key in ("codes", "mu_pri", "logvar_pri", "mu_post", "logvar_post"):
        torch.testing.assert_close(getattr(fast, key), getattr(ref, key), rtol=1e-9, atol=1e-10)
    if attention:
        torch.testing.assert_close(fast.att_weights, ref.att_weights)
    assert g_fast.keys() == g_ref.keys()
    for n in g_ref:
        torch.testing.assert_close(g_fast[n], g_ref[n], rtol=1e-8, atol=1e-10, msg=n)


def test_generate_matches_plain_loop_with_prior_samples_for_mixed_lengths():
    cfg, vae = make_vae()
    word_emb, pos, cap_len = (t.double() if t.is_floating_point() else t for t in caption_batch())
    m_lens = torch.tensor([24, 12, 20])
    out = vae.generate(word_emb, pos, cap_len, m_lens, generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        ref = vae.plain_loop(word_emb, pos, cap_len, m_lens, generator=torch.Generator().manual_seed(3))
    torch.testing.assert_close(out.codes, ref.codes)
    torch.testing.assert_close(out.mu_pri, ref.mu_pri)
    assert out.mu_post is None and out.lengths.tolist() == [6, 3, 5]
    assert out.att_weights.shape == (3, 7, 6)
    torch.testing.assert_close(out.att_weights, ref.att_weights)


def test_generate_is_reproducible_per_seed_and_diverse_across_seeds():
    _, vae = make_vae(dtype=torch.float32)
    word_emb, pos, cap_len = caption_batch()
    m = torch.tensor([16, 16, 16])
    a = vae.generate(word_emb, pos, cap_len, m, generator=torch.Generator().manual_seed(0)).codes
    b = vae.generate(word_emb, pos, cap_len, m, generator=torch.Generator().manual_seed(0)).codes
    c = vae.generate(word_emb, pos, cap_len, m, generator=torch.Generator().manual_seed(1)).codes
    assert torch.equal(a, b)
    assert not torch.allclose(a, c)


# ---------------------------------------------------------------- ablation switches
SWITCHES = list(itertools.product([True, False], repeat=4))


@pytest.mark.parametrize("snippets,attention,pos_tags,tta", SWITCHES,
                         ids=[f"snc{int(a)}-att{int(b)}-pos{int(c)}-poe{int(d)}" for a, b, c, d in SWITCHES])
def test_every_switch_combination_trains_and_generates_with_right_shapes(snippets, attention, pos_tags, tta):
    torch.manual_seed(0)
    cfg = smoke_cfg(f"vae.snippets={snippets}", f"vae.attention={attention}",
                    f"text.pos_tags={pos_tags}", f"vae.tta_encoding={tta}")
    vae = build_temporal_vae(cfg)
    D = cfg.data.dim_pose
    B, S, L = 2, 3, 6
    word_emb, pos, cap_len = caption_batch(B, L, lengths=(6, 3))
    motion = torch.randn(B, 4 * S, D)
    if snippets:
        enc, dec = build_movement_autoencoder(cfg)
        enc.eval()
        vae.set_start_code(start_code(enc))
        with torch.no_grad():
            codes = enc(drop_contacts(motion))  # (B, S, C)
        m_lens = torch.tensor([4 * S, 4 * S + 8])
    else:
        codes = motion[:, :S]  # one frame per step
        m_lens = torch.tensor([S, S + 5])
    assert vae.code_dim == (cfg.autoencoder.latent if snippets else D)
    for tf in (False, True):
        out = vae(word_emb, pos, cap_len, codes, m_lens, teacher_force=tf, generator=torch.Generator().manual_seed(0))
        assert out.codes.shape == codes.shape
        assert out.mu_post.shape == out.mu_pri.shape == (B, S, cfg.vae.z_dim)
        fake_motion = dec(out.codes) if snippets else None
        losses = vae_losses(out, codes, fake_motion, motion if snippets else None)
        vae.zero_grad()
        losses["loss"].backward()
        assert torch.isfinite(losses["loss"])
        grads = [p.grad for p in vae.parameters() if p.grad is not None]
        assert grads and all(torch.isfinite(g).all() for g in grads)
        if attention:
            assert out.att_weights.shape == (B, L, S)
        else:
            assert out.att_weights is None and vae.attention is None
    gen = vae.generate(word_emb, pos, cap_len, m_lens, generator=torch.Generator().manual_seed(0))
    steps = int(m_lens.max()) // vae.unit
    assert gen.codes.shape == (B, steps, vae.code_dim)
    assert torch.isfinite(gen.codes).all()
    assert gen.lengths.tolist() == (m_lens // vae.unit).tolist()
    if attention:
        assert gen.att_weights.shape == (B, L, steps)
        torch.testing.assert_close(gen.att_weights.sum(1), torch.ones(B, steps))
    # no PE module at all when the switch is off; no POS layer without POS tags
    assert (vae.prior.positional_encoder is not None) == tta
    assert (vae.text_encoder.pos_emb is not None) == pos_tags


def test_without_pos_tags_the_generator_ignores_the_pos_onehot():
    _, vae = make_vae("text.pos_tags=false", dtype=torch.float32)
    word_emb, pos, cap_len = caption_batch()
    m = torch.tensor([16, 16, 16])
    a = vae.generate(word_emb, pos, cap_len, m, generator=torch.Generator().manual_seed(0)).codes
    b = vae.generate(word_emb, torch.roll(pos, 1, dims=-1), cap_len, m, generator=torch.Generator().manual_seed(0)).codes
    assert torch.equal(a, b)


@pytest.mark.parametrize("tta", [True, False])
def test_time_to_arrival_changes_the_output_only_when_encoding_is_on(tta):
    _, vae = make_vae(f"vae.tta_encoding={tta}", dtype=torch.float32)
    word_emb, pos, cap_len = caption_batch()
    codes = torch.randn(3, 4, vae.code_dim)
    outs = [vae(word_emb, pos, cap_len, codes, torch.tensor([m] * 3), True,
                generator=torch.Generator().manual_seed(0)).codes for m in (16, 40)]
    assert torch.allclose(outs[0], outs[1]) != tta


def test_without_snippets_time_to_arrival_counts_frames():
    vae = build_temporal_vae(smoke_cfg("vae.snippets=false"))
    assert vae.unit == 1 and vae.code_dim == 263
    word_emb, pos, cap_len = caption_batch()
    gen = vae.generate(word_emb, pos, cap_len, torch.tensor([10, 7, 9]))
    assert gen.codes.shape == (3, 10, 263)
    assert torch.equal(vae.start_code, torch.zeros(263))  # the mean pose in normalised space


def test_training_forward_rejects_lengths_shorter_than_the_window():
    _, vae = make_vae(dtype=torch.float32)
    word_emb, pos, cap_len = caption_batch()
    with pytest.raises(T2MLabError, match="m_lens"):
        vae(word_emb, pos, cap_len, torch.randn(3, 5, vae.code_dim), torch.tensor([8, 20, 20]), True)


# ------------------------------------------------------------------------ pieces
def test_positional_encoding_is_the_eq5_sinusoid():
    pe = PositionalEncoding(6, max_len=50)
    p = 7
    expected = []
    for i in range(3):
        angle = p / 10000 ** (2 * i / 6)
        expected += [math.sin(angle), math.cos(angle)]
    torch.testing.assert_close(pe(torch.tensor([p]))[0], torch.tensor(expected))
    assert pe.pe.shape == (50, 6) and "pe" in pe.state_dict()


def test_kl_is_zero_for_equal_gaussians_and_matches_torch_distributions():
    g = torch.Generator().manual_seed(0)
    mu_q, lv_q, mu_p, lv_p = (torch.randn(2, 3, 4, generator=g) for _ in range(4))
    assert kl_divergence(mu_q, lv_q, mu_q, lv_q).abs() < 1e-6
    q = torch.distributions.Normal(mu_q, (0.5 * lv_q).exp())
    p = torch.distributions.Normal(mu_p, (0.5 * lv_p).exp())
    expected = torch.distributions.kl_divergence(q, p).sum() / 6  # summed over Z, mean over S*B
    torch.testing.assert_close(kl_divergence(mu_q, lv_q, mu_p, lv_p), expected)


def test_eq6_losses_are_smooth_l1_means_weighted_as_the_official_trainer():
    # SmoothL1 with beta 1 (official-t2m-code.md §5.3): 0.5 d^2 below |d| = 1, |d| - 0.5 above;
    # one element on each side tells it from L1 (|d|) and from MSE (d^2)
    from t2mlab.models.temporal_vae import VAEOutput

    def huber(d):
        d = d.abs()
        return torch.where(d < 1, 0.5 * d * d, d - 0.5).mean()

    codes = torch.zeros(1, 2, 2)
    pred = torch.tensor([[[0.5, 3.0], [-0.2, -2.0]]])  # (B, S, C)
    mu = torch.zeros(1, 2, 3)
    out = VAEOutput(pred, mu, mu, mu + 1.0, mu, None, torch.tensor([2]))
    motion, fake = torch.zeros(1, 8, 4), torch.linspace(-3, 3, 32).reshape(1, 8, 4)
    got = vae_losses(out, codes, fake, motion, lambda_kld=0.01, lambda_rec_mot=2.0, lambda_rec_code=3.0)
    rec_code, rec_mot = huber(pred), huber(fake)
    assert rec_code.item() == pytest.approx((0.125 + 2.5 + 0.02 + 1.5) / 4)
    kl = kl_divergence(mu + 1.0, mu, mu, mu)  # 0.5 * 3 per step
    assert kl.item() == pytest.approx(1.5)
    for k, v in {"rec_code": rec_code, "rec_mot": rec_mot, "kl": kl,
                 "loss": 2.0 * rec_mot + 3.0 * rec_code + 0.01 * kl}.items():
        torch.testing.assert_close(got[k], v, msg=k)
    # w/o SnC: the codes are the frames, one term weighted by lambda_rec_mot
    alone = vae_losses(out, codes, None, None, lambda_kld=0.01, lambda_rec_mot=2.0, lambda_rec_code=3.0)
    torch.testing.assert_close(alone["loss"], 2.0 * rec_code + 0.01 * kl)


@pytest.mark.parametrize("path", ["forward", "plain_loop", "generate"])
def test_time_to_arrival_counts_down_from_the_snippet_count_in_all_three_networks(path, monkeypatch):
    # Eq. 5 / official §4.2: at step i every network adds PE[m_len // 4 - i] (0 once past the end)
    from t2mlab.models.temporal_vae import PositionalEncoding

    _, vae = make_vae(dtype=torch.float32)
    seen = {}
    real = PositionalEncoding.forward

    def spy(self, tta):
        seen.setdefault(id(self), []).append(tta.clone())
        return real(self, tta)

    monkeypatch.setattr(PositionalEncoding, "forward", spy)
    word_emb, pos, cap_len = caption_batch()
    m_lens = torch.tensor([16, 21, 24])  # 4, 5 and 6 snippets
    g = torch.Generator().manual_seed(0)
    codes = torch.randn(3, 4, vae.code_dim)
    if path == "forward":
        vae(word_emb, pos, cap_len, codes, m_lens, False, generator=g)
    elif path == "plain_loop":
        vae.plain_loop(word_emb, pos, cap_len, m_lens, codes=codes, generator=g)
    else:
        vae.generate(word_emb, pos, cap_len, m_lens, generator=g)
    S = 6 if path == "generate" else 4
    expected = (torch.tensor([4, 5, 6]).unsqueeze(0) - torch.arange(S).unsqueeze(1)).clamp(min=0)  # (S, B)
    nets = [vae.prior, vae.posterior, vae.generator] if path != "generate" else [vae.prior, vae.generator]
    for net in nets:
        calls = seen[id(net.positional_encoder)]
        got = calls[0] if len(calls) == 1 else torch.stack(calls)  # fast path: one (S, B) lookup
        assert torch.equal(got.reshape(S, 3), expected), type(net).__name__


def test_attention_precompute_equals_forward_and_mask_removes_padding():
    torch.manual_seed(0)
    att = AttLayer(5, 6, 4)
    q, words = torch.randn(2, 5), torch.randn(2, 4, 6)
    words[1, 2:] = 0  # zero padding, as the text encoder gives
    mask = padding_mask(torch.tensor([4, 2]), 4)
    out, w = att(q, words, mask)
    k, v = att.precompute(words)
    out2, w2 = att.step(q, k, v, mask)
    torch.testing.assert_close(out, out2)
    assert torch.all(w[1, 2:] == 0)
    torch.testing.assert_close(w.sum(-1), torch.ones(2))
    _, w_official = att(q, words, None)  # official: padded keys are 0 -> score 0, still mass
    assert torch.all(w_official[1, 2:] > 0)
    assert torch.allclose(w_official[1, 2], w_official[1, 3])
    assert att.W_k.bias is None and att.W_q.bias is not None


def test_text_encoder_is_batch_order_invariant_and_zero_on_padding():
    torch.manual_seed(0)
    enc = TextEncoderBiGRU(300, 15, 8)
    word_emb, pos, cap_len = caption_batch()
    words, sent = enc(word_emb, pos, cap_len)
    perm = torch.tensor([2, 0, 1])
    words_p, sent_p = enc(word_emb[perm], pos[perm], cap_len[perm])  # unsorted lengths are fine
    torch.testing.assert_close(words_p, words[perm])
    torch.testing.assert_close(sent_p, sent[perm])
    assert torch.all(words[1, 4:] == 0) and words.shape == (3, 7, 16)


@pytest.mark.parametrize("flip", [True, False])
def test_official_flip_moves_the_backward_summary_to_the_last_word(flip):
    torch.manual_seed(0)
    enc = TextEncoderBiGRU(300, 15, 8, official_flip=flip)
    word_emb, pos, cap_len = caption_batch()
    words, sent = enc(word_emb, pos, cap_len)
    H = 8
    for b, n in enumerate(cap_len.tolist()):
        # the backward GRU's final state (it has read the whole caption) sits at word 0 in a
        # textbook BiGRU and at word n-1 after the official flip
        where = n - 1 if flip else 0
        torch.testing.assert_close(words[b, where, H:], sent[b, H:])
        torch.testing.assert_close(words[b, n - 1, :H], sent[b, :H])


def test_snippet_autoencoder_rates_and_contact_free_encoder():
    torch.manual_seed(0)
    cfg = smoke_cfg()
    enc, dec = build_movement_autoencoder(cfg)
    assert enc.input_size == 259
    motion = torch.randn(2, 43, 263)
    codes = enc(drop_contacts(motion))
    assert codes.shape == (2, 10, cfg.autoencoder.latent)  # floor(43 / 4)
    assert dec(codes).shape == (2, 40, 263)
    with pytest.raises(T2MLabError, match="foot contacts"):
        enc(motion)
    enc.eval()
    m2 = motion.clone()
    m2[..., -4:] = 99.0
    torch.testing.assert_close(enc(drop_contacts(m2)), enc(drop_contacts(motion)))
    torch.testing.assert_close(start_code(enc), enc(torch.zeros(1, 4, 259))[0, 0])
    assert all(float(m.bias.detach().abs().max()) == 0 for m in enc.modules() if isinstance(m, torch.nn.Conv1d))


def test_autoencoder_loss_is_eq2_with_official_means():
    recon = torch.zeros(1, 4, 2)
    motion = torch.ones(1, 4, 2)
    codes = torch.tensor([[[1.0, -1.0], [3.0, -1.0]]])  # |c| mean 1.5, smooth L1 mean 1.0
    out = autoencoder_loss(recon, motion, codes, lambda_sparsity=0.1, lambda_smooth=0.01)
    assert out["rec"].item() == pytest.approx(1.0)
    assert out["sparsity"].item() == pytest.approx(1.5)
    assert out["smooth"].item() == pytest.approx(1.0)
    assert out["loss"].item() == pytest.approx(1.0 + 0.15 + 0.01)


def test_length_estimator_bins_and_resampling_rule():
    cfg = smoke_cfg()
    est = build_length_estimator(cfg)
    word_emb, pos, cap_len = caption_batch()
    assert est(word_emb, pos, cap_len).shape == (3, 50)
    short = torch.full((4, 50), -1e9)
    short[:, 3] = 0
    g = torch.Generator().manual_seed(0)
    assert sample_snippet_lengths(short, g, min_mov_length=10).tolist() == [3] * 4  # kept anyway
    mixed = torch.full((2000, 50), -1e9)
    mixed[:, 3] = 0
    mixed[:, 20] = 0  # half the first draws are short; two redraws leave ~1/8 short
    draws = sample_snippet_lengths(mixed, torch.Generator().manual_seed(0), min_mov_length=10)
    frac_short = (draws == 3).float().mean().item()
    assert 0.09 < frac_short < 0.16
    none = sample_snippet_lengths(mixed, torch.Generator().manual_seed(0), resample=0)
    assert 0.45 < (none == 3).float().mean().item() < 0.55


def test_contrastive_loss_known_values_and_shift_range():
    t = torch.zeros(3, 2)
    m = torch.zeros(3, 2)
    m[:, 0] = 3.0  # every pair is 3 apart (pairwise_distance adds eps 1e-6)
    out = contrastive_loss(t, m, margin=10.0, generator=torch.Generator().manual_seed(0))
    assert out["pos"].item() == pytest.approx(9.0, rel=1e-4)
    assert out["neg"].item() == pytest.approx(49.0, rel=1e-4)
    shifts = {int(contrastive_loss(t, m, generator=torch.Generator().manual_seed(s))["shift"]) for s in range(60)}
    assert shifts == {0, 1}  # randint(0, B-1): 0 included, B-1 excluded (official)


def test_evaluator_motion_encoder_uses_only_valid_snippets():
    torch.manual_seed(0)
    cfg = smoke_cfg()
    _, motion_enc = build_evaluator(cfg)
    codes = torch.randn(2, 6, cfg.autoencoder.latent)
    a = motion_enc(codes, torch.tensor([6, 3]))
    codes2 = codes.clone()
    codes2[1, 3:] = 50.0  # beyond the length: must not matter
    torch.testing.assert_close(motion_enc(codes2, torch.tensor([6, 3])), a)


def test_deferred_weight_gradient_equals_autograd_including_unused_steps():
    from t2mlab.models.deferred import DeferredWeight, gru_cell

    torch.manual_seed(0)
    cell = torch.nn.GRUCell(4, 3).double()
    xs = torch.randn(5, 2, 4, dtype=torch.float64)

    def run(deferred):
        cell.zero_grad()
        w_ih = DeferredWeight(cell.weight_ih) if deferred else (lambda x: x @ cell.weight_ih.t())
        w_hh = DeferredWeight(cell.weight_hh) if deferred else (lambda x: x @ cell.weight_hh.t())
        h = torch.zeros(2, 3, dtype=torch.float64)
        outs = []
        for t in range(5):
            h = gru_cell(xs[t], h, w_ih, w_hh, cell.bias_ih, cell.bias_hh)
            outs.append(h)
        (outs[2].sum() * 3 + outs[3].square().sum()).backward()  # step 4 does not reach the loss
        return [p.grad.clone() for p in cell.parameters()], outs

    g_plain, outs = run(False)
    g_def, _ = run(True)
    for a, b in zip(g_plain, g_def):
        torch.testing.assert_close(a, b)
    h = torch.zeros(2, 3, dtype=torch.float64)
    for t in range(5):
        h = cell(xs[t], h)
    torch.testing.assert_close(h, outs[-1])  # the written-out cell is nn.GRUCell


def test_deferred_operand_gradient_equals_autograd_for_scores_and_mixes():
    from t2mlab.models.deferred import DeferredOperand

    torch.manual_seed(0)
    B, L, N, S = 3, 5, 4, 6
    keys0 = torch.randn(B, L, N, dtype=torch.float64, requires_grad=True)
    vals0 = torch.randn(B, L, N, dtype=torch.float64, requires_grad=True)
    q0 = torch.randn(B, N, dtype=torch.float64, requires_grad=True)

    def run(deferred):
        for t in (keys0, vals0, q0):
            t.grad = None
        if deferred:
            kd, vd = DeferredOperand(keys0), DeferredOperand(vals0)
            score, mix = kd.score, vd.mix
        else:
            score = lambda q: torch.bmm(keys0, q.unsqueeze(-1)).squeeze(-1)  # noqa: E731
            mix = lambda w: torch.bmm(w.unsqueeze(1), vals0).squeeze(1)  # noqa: E731
        q, outs = q0, []
        for _ in range(S):  # a recurrence: each step's query depends on the last mix
            w = torch.softmax(score(q), -1)  # (B, L)
            q = torch.tanh(mix(w) + q)  # (B, N)
            outs.append(q)
        (outs[2].sum() + outs[4].square().sum()).backward()  # the last step does not reach the loss
        return [t.grad.clone() for t in (keys0, vals0, q0)], outs

    g_plain, o_plain = run(False)
    g_def, o_def = run(True)
    for a, b in zip(o_plain, o_def):
        torch.testing.assert_close(a, b)
    for a, b in zip(g_plain, g_def):
        torch.testing.assert_close(a, b)
    with torch.no_grad():  # inactive: plain bmm, same values
        torch.testing.assert_close(DeferredOperand(vals0).mix(torch.ones(B, L, dtype=torch.float64)), vals0.sum(1))
