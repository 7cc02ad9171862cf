"""The T2M networks against INDEPENDENT references written from the fact sheet and the paper.

``test_models.py`` checks the fast VAE loop against ``TemporalVAE.plain_loop``, which calls the
same modules, so a bug in shared code (the input MLP, the attention softmax, the PE addition,
the reparameterisation, the text encoder's front-end) passes it. Here every number is
recomputed in float64 NumPy from the modules' own ``state_dict`` with nothing but matmuls,
tanh/sigmoid, softmax and hand-written cells, following
``../shared/design/official-t2m-code.md`` (§3.2, §3.3, §4.2, §4.4) and the paper (Eq. 4, 5):

- text encoder: ``x = word + pos_emb(onehot)`` (added), ``input_emb``, a BiGRU (GRU cell in the
  ``torch.nn.GRUCell`` convention, gates r, z, n) from the learned h0, sentence feature
  ``[h_fwd_final, h_bwd_final]``, word features zero on padding, backward half flipped over the
  valid length when ``official_flip`` is on;
- local word attention (Eq. 4): ``softmax(K q / sqrt(d_att)) V`` with ``W_k`` bias-free; padded
  words are left out of the softmax when t2mlab's mask is on (``vae.attention_mask``, default)
  and take mass (score 0, value ``W_v``'s bias) without it (official);
- time-to-arrival (Eq. 5): ``PE[p, 2i] = sin(p / 10000^(2i/d))``, ``PE[p, 2i+1] = cos(...)``,
  ``p = m_len // 4 - i``;
- prior / posterior: ``LReLU_0.2(LayerNorm(W x + b)) + PE[tta]`` -> GRU cell -> ``mu``, ``logvar``
  heads; ``z = mu + eps * exp(logvar / 2)``;
- generator: the same input block on ``[prev, att, z]`` -> GRU cell -> Linear, LayerNorm,
  LReLU, Linear; hidden states start at ``z2init(sentence)``; the attention query is the
  generator's hidden state from before the step.

All parameters (LayerNorm gains and zero-initialised biases included) are perturbed away from
their initial values so that a dropped term cannot hide behind a 1 or a 0. The noise eps is
reproduced through the public ``generator`` argument: the loop documents that it draws all its
noise up front, ``torch.randn(S, B, Z, generator=...)`` on the CPU generator.
"""

import math

import numpy as np
import pytest
import torch

from t2mlab.config import preset
from t2mlab.models import AttLayer, PositionalEncoding, build_temporal_vae, padding_mask
from t2mlab.models.temporal_vae import TextDecoder, TextVAEDecoder
from t2mlab.models.text_encoder import TextEncoderBiGRU

ATOL = RTOL = 1e-5  # float32 modules against float64 references
LEAK = 0.2  # LeakyReLU slope of every official activation (§3.1)
LN_EPS = 1e-5  # PyTorch LayerNorm default (the official code keeps the defaults)


# ------------------------------------------------------------ the reference, in NumPy
def npy(t: torch.Tensor) -> np.ndarray:
    return t.detach().double().cpu().numpy()


def weights(module: torch.nn.Module, prefix: str = "") -> dict[str, np.ndarray]:
    """The module's state_dict as float64 arrays (keys without ``prefix``)."""
    return {k[len(prefix):]: npy(v) for k, v in module.state_dict().items() if k.startswith(prefix)}


def sigmoid(x):
    return 1.0 / (1.0 + np.exp(-x))


def lrelu(x):
    return np.where(x > 0, x, LEAK * x)


def layer_norm(x, gain, bias):
    mean = x.mean(-1, keepdims=True)
    var = ((x - mean) ** 2).mean(-1, keepdims=True)  # biased variance, as LayerNorm
    return (x - mean) / np.sqrt(var + LN_EPS) * gain + bias


def linear(x, w, b=None):
    y = x @ w.T
    return y if b is None else y + b


def gru_cell(x, h, w_ih, w_hh, b_ih, b_hh):
    """torch.nn.GRUCell: r = s(W_ir x + b_ir + W_hr h + b_hr), z likewise,
    n = tanh(W_in x + b_in + r * (W_hn h + b_hn)), h' = (1 - z) n + z h."""
    H = h.shape[-1]
    gi, gh = x @ w_ih.T + b_ih, h @ w_hh.T + b_hh
    r = sigmoid(gi[..., :H] + gh[..., :H])
    z = sigmoid(gi[..., H:2 * H] + gh[..., H:2 * H])
    n = np.tanh(gi[..., 2 * H:] + r * gh[..., 2 * H:])
    return (1 - z) * n + z * h


def softmax(x):
    e = np.exp(x - x.max(-1, keepdims=True))
    return e / e.sum(-1, keepdims=True)


def sinusoid(p: int, d: int) -> np.ndarray:
    """Eq. 5 for one time-to-arrival p, element by element with math.sin / math.cos."""
    out = np.zeros(d)
    for j in range(d):
        i = j // 2
        angle = p / 10000 ** (2 * i / d)
        out[j] = math.sin(angle) if j % 2 == 0 else math.cos(angle)
    return out


def ref_text_encoder(W, word_emb, pos_onehot, cap_len, use_pos=True, flip=True):
    """(B, L, E), (B, L, P), (B,) -> word features (B, L, 2H), sentence (B, 2H)."""
    B, L, _ = word_emb.shape
    H = W["hidden"].shape[-1]
    x = word_emb + (linear(pos_onehot, W["pos_emb.weight"], W["pos_emb.bias"]) if use_pos else 0.0)
    x = linear(x, W["input_emb.weight"], W["input_emb.bias"])  # (B, L, H)
    fwd_w = [W[f"gru.{n}_l0"] for n in ("weight_ih", "weight_hh", "bias_ih", "bias_hh")]
    bwd_w = [W[f"gru.{n}_l0_reverse"] for n in ("weight_ih", "weight_hh", "bias_ih", "bias_hh")]
    words, sentence = np.zeros((B, L, 2 * H)), np.zeros((B, 2 * H))
    for b in range(B):
        n = int(cap_len[b])
        h, fwd = W["hidden"][0, 0], np.zeros((n, H))
        for t in range(n):
            h = gru_cell(x[b, t], h, *fwd_w)
            fwd[t] = h
        h, bwd = W["hidden"][1, 0], np.zeros((n, H))
        for t in reversed(range(n)):
            h = gru_cell(x[b, t], h, *bwd_w)
            bwd[t] = h
        sentence[b] = np.concatenate([fwd[n - 1], bwd[0]])
        words[b, :n, :H] = fwd
        words[b, :n, H:] = bwd[::-1] if flip else bwd  # official: position t holds h_bwd_{n-1-t}
    return words, sentence


def ref_attention(W, query, words, n_valid=None):
    """Eq. 4. query (B, Hq), words (B, L, Hw); n_valid (B,) masks padded words, None = official."""
    q = linear(query, W["W_q.weight"], W["W_q.bias"])  # (B, A)
    k = linear(words, W["W_k.weight"])  # no bias
    v = linear(words, W["W_v.weight"], W["W_v.bias"])  # (B, L, A)
    scores = np.einsum("bla,ba->bl", k, q) / math.sqrt(q.shape[-1])
    if n_valid is not None:
        scores = np.where(np.arange(words.shape[1])[None] < np.asarray(n_valid)[:, None], scores, -np.inf)
    w = softmax(scores)  # (B, L)
    return np.einsum("bl,bla->ba", w, v), w


def ref_input_block(W, x, tta, use_pe=True):
    """emb = Linear + LayerNorm + LReLU on the concatenated input, then + PE[tta] (§4.4)."""
    h = lrelu(layer_norm(linear(x, W["emb.0.weight"], W["emb.0.bias"]), W["emb.1.weight"], W["emb.1.bias"]))
    if use_pe:
        h = h + np.stack([sinusoid(int(p), h.shape[-1]) for p in tta])
    return h


def ref_gru(W, x, h):
    return gru_cell(x, h, W["gru.0.weight_ih"], W["gru.0.weight_hh"], W["gru.0.bias_ih"], W["gru.0.bias_hh"])


def ref_gaussian_step(W, x, h, tta, use_pe=True):
    """Prior / posterior (official TextDecoder, 1 layer) -> mu, logvar, new hidden."""
    h = ref_gru(W, ref_input_block(W, x, tta, use_pe), h)
    return linear(h, W["mu_net.weight"], W["mu_net.bias"]), linear(h, W["logvar_net.weight"], W["logvar_net.bias"]), h


def ref_generator_step(W, x, h, tta, use_pe=True):
    """Generator (official TextVAEDecoder, 1 layer) -> next code, new hidden."""
    h = ref_gru(W, ref_input_block(W, x, tta, use_pe), h)
    o = lrelu(layer_norm(linear(h, W["output.0.weight"], W["output.0.bias"]),
                         W["output.1.weight"], W["output.1.bias"]))
    return linear(o, W["output.3.weight"], W["output.3.bias"]), h


def ref_vae_loop(vae, word_emb, pos, cap_len, m_lens, eps, codes=None, teacher_force=False,
                 mask=True, use_pos=True, use_pe=True, attention=True, flip=True):
    """The §4.2 loop. codes given: posterior z (training); None: prior z (generation)."""
    P = {name: weights(getattr(vae, name)) for name in ("text_encoder", "prior", "posterior", "generator")}
    if attention:
        P["attention"] = weights(vae.attention)
    word_emb, pos = npy(word_emb), npy(pos)
    cap = np.asarray(cap_len)
    words, sent = ref_text_encoder(P["text_encoder"], word_emb, pos, cap, use_pos, flip)
    words = words[:, :cap.max()]  # padded to the batch's longest caption (official)
    B = word_emb.shape[0]
    tta0 = np.asarray(m_lens) // 4
    train = codes is not None
    S = codes.shape[1] if train else int(tta0.max())
    init = {n: linear(sent, P[n]["z2init.weight"], P[n]["z2init.bias"]) for n in ("prior", "posterior", "generator")}
    hp, hq, hd = init["prior"], init["posterior"], init["generator"]
    prev = np.broadcast_to(npy(vae.start_code), (B, vae.code_dim))
    out = {k: [] for k in ("codes", "mu_pri", "logvar_pri", "mu_post", "logvar_post", "att")}
    for i in range(S):
        if attention:
            att, w = ref_attention(P["attention"], hd, words, cap if mask else None)
            out["att"].append(w)
        else:
            att = linear(sent, npy(vae.sent_to_att.weight), npy(vae.sent_to_att.bias))
        tta = tta0 - i
        mu_p, lv_p, hp = ref_gaussian_step(P["prior"], np.concatenate([prev, att], -1), hp, tta, use_pe)
        out["mu_pri"].append(mu_p)
        out["logvar_pri"].append(lv_p)
        mu, lv = mu_p, lv_p
        if train:
            code_i = npy(codes[:, i])
            mu, lv, hq = ref_gaussian_step(P["posterior"], np.concatenate([prev, code_i, att], -1), hq, tta, use_pe)
            out["mu_post"].append(mu)
            out["logvar_post"].append(lv)
        z = mu + eps[i] * np.exp(0.5 * lv)  # reparameterisation: std = exp(logvar / 2)
        fake, hd = ref_generator_step(P["generator"], np.concatenate([prev, att, z], -1), hd, tta, use_pe)
        out["codes"].append(fake)
        prev = npy(codes[:, i]) if (train and teacher_force) else fake
    stacked = {k: np.stack(v, 1) for k, v in out.items() if v}  # (B, S, ·)
    if "att" in stacked:
        stacked["att"] = np.transpose(stacked["att"], (0, 2, 1))  # (B, L', S)
    return stacked


# ------------------------------------------------------------------------ fixtures
def perturb(module: torch.nn.Module, seed: int, scale: float = 0.2) -> None:
    """Move every parameter off its initial value (LayerNorm 1/0, zero biases)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in module.parameters():
            p.add_(scale * torch.randn(p.shape, generator=g))


def caption_batch(B=3, L=7, E=300, P=15, seed=0, lengths=(7, 4, 5)):
    g = torch.Generator().manual_seed(seed)
    word_emb = 0.5 * torch.randn(B, L, E, generator=g)
    pos = torch.zeros(B, L, P)
    tags = torch.randint(0, P, (B, L), generator=g)
    pos[torch.arange(B).unsqueeze(1), torch.arange(L).unsqueeze(0), tags] = 1
    return word_emb, pos, torch.tensor(lengths[:B])


def make_vae(*over, seed=0):
    torch.manual_seed(seed)
    cfg = preset("smoke", list(over))
    vae = build_temporal_vae(cfg)  # float32
    perturb(vae, seed + 100)
    g = torch.Generator().manual_seed(seed + 200)
    vae.set_start_code(torch.randn(vae.code_dim, generator=g))
    return cfg, vae


def close(got: torch.Tensor, want: np.ndarray, what: str) -> None:
    np.testing.assert_allclose(npy(got), want, rtol=RTOL, atol=ATOL, err_msg=what)


# --------------------------------------------------------------------- text encoder
@pytest.mark.parametrize("pos_tags,flip", [(True, True), (True, False), (False, True)])
def test_text_encoder_equals_numpy_bigru(pos_tags, flip):
    torch.manual_seed(1)
    enc = TextEncoderBiGRU(300, 15, 6, use_pos=pos_tags, official_flip=flip)
    perturb(enc, 2)
    word_emb, pos, cap_len = caption_batch()
    words, sent = enc(word_emb, pos, cap_len)
    ref_words, ref_sent = ref_text_encoder(weights(enc), npy(word_emb), npy(pos), cap_len.numpy(), pos_tags, flip)
    close(words, ref_words, "word features")
    close(sent, ref_sent, "sentence feature")


def test_with_pos_tags_the_pos_onehot_changes_the_text_encoder_output():
    torch.manual_seed(1)
    enc = TextEncoderBiGRU(300, 15, 6, use_pos=True)
    word_emb, pos, cap_len = caption_batch()  # default init: only pos_emb's Xavier weights carry POS
    words, sent = enc(word_emb, pos, cap_len)
    pos2 = pos.clone()
    pos2[0, 2] = torch.roll(pos[0, 2], 3)  # a different tag for one word of item 0
    words2, sent2 = enc(word_emb, pos2, cap_len)
    assert (sent2[0] - sent[0]).abs().max() > 1e-3
    assert (words2[0, 2, :6] - words[0, 2, :6]).abs().max() > 1e-3  # forward state at that word
    torch.testing.assert_close(words2[0, :2, :6], words[0, :2, :6])  # forward states before it: causal
    torch.testing.assert_close(sent2[1:], sent[1:])  # other items untouched
    # and the change is exactly what the reference predicts
    ref_words2, ref_sent2 = ref_text_encoder(weights(enc), npy(word_emb), npy(pos2), cap_len.numpy())
    close(words2, ref_words2, "word features, changed tag")
    close(sent2, ref_sent2, "sentence, changed tag")


def test_vae_text_encoder_with_pos_tags_equals_reference_and_uses_the_tags():
    _, vae = make_vae("text.pos_tags=true")
    word_emb, pos, cap_len = caption_batch()
    words, sent, _, Lmax = vae.encode_text(word_emb, pos, cap_len)
    ref_words, ref_sent = ref_text_encoder(weights(vae.text_encoder), npy(word_emb), npy(pos), cap_len.numpy())
    assert Lmax == 7
    close(words, ref_words, "word features")
    close(sent, ref_sent, "sentence")
    _, sent_other, _, _ = vae.encode_text(word_emb, torch.roll(pos, 1, dims=-1), cap_len)
    assert (sent_other - sent).abs().max() > 1e-3


# ------------------------------------------------------------------------ attention
@pytest.mark.parametrize("masked", [True, False])
def test_attention_is_eq4_scaled_dot_product(masked):
    torch.manual_seed(3)
    att = AttLayer(6, 10, 4)
    perturb(att, 4)
    g = torch.Generator().manual_seed(5)
    query, words = torch.randn(2, 6, generator=g), 2 * torch.randn(2, 5, 10, generator=g)
    words[1, 3:] = 0  # zero padding, as the text encoder gives
    n_valid = [5, 3]
    mask = padding_mask(torch.tensor(n_valid), 5) if masked else None
    out, w = att(query, words, mask)
    ref_out, ref_w = ref_attention(weights(att), npy(query), npy(words), n_valid if masked else None)
    close(w, ref_w, "attention weights")
    close(out, ref_out, "attentive vector")
    if masked:
        assert torch.all(w[1, 3:] == 0)
    else:  # official: a padded word has key 0 -> score 0 -> weight 1/sum(exp), value W_v.bias
        s = npy(att.W_k(words[1]) @ att.W_q(query[1])) / 2.0  # sqrt(d_att) = 2
        np.testing.assert_allclose(npy(w[1, 3]), 1.0 / np.exp(s).sum(), rtol=RTOL)


def test_attention_scaling_is_one_over_sqrt_d_att():
    """Eq. 4 and the fact sheet (§3.2 AttLayer: score = K q / sqrt(512)): doubling the
    projected query is the same as scaling the scores by 2 / sqrt(d)."""
    torch.manual_seed(3)
    att = AttLayer(4, 4, 16)
    keys = torch.randn(1, 5, 16)
    q = torch.randn(1, 16)
    w = att.softmax(torch.bmm(keys, q.unsqueeze(-1)).squeeze(-1))  # the loop's path: q already projected
    dots = npy(keys[0] @ q[0])
    np.testing.assert_allclose(npy(w[0]), softmax(dots / 4.0), rtol=RTOL, atol=ATOL)  # sqrt(16) = 4
    assert not np.allclose(npy(w[0]), softmax(dots), atol=1e-3)


# ----------------------------------------------------------------- time-to-arrival PE
@pytest.mark.parametrize("d", [16, 7])
def test_positional_encoding_values_are_eq5_by_hand(d):
    pe = PositionalEncoding(d, max_len=300)
    ps = [0, 1, 2, 5, 10, 49]
    got = pe(torch.tensor(ps))
    assert got.shape == (len(ps), d)
    close(got, np.stack([sinusoid(p, d) for p in ps]), "PE")
    # the 299th row too, where float32 arguments of a few hundred radians cost ~1e-5
    np.testing.assert_allclose(npy(pe(torch.tensor([299])))[0], sinusoid(299, d), atol=1e-4)
    # a few values written out: PE[p, 0] = sin p, PE[p, 1] = cos p, PE[p, 2] = sin(p / 10000^(2/d))
    np.testing.assert_allclose(npy(got[3, :3]), [math.sin(5), math.cos(5), math.sin(5 / 10000 ** (2 / d))], atol=ATOL)


def test_the_vae_networks_use_the_eq5_table():
    _, vae = make_vae()
    for net in (vae.prior, vae.posterior, vae.generator):
        close(net.pe(torch.tensor([1, 4, 9])), np.stack([sinusoid(p, 16) for p in (1, 4, 9)]), "PE table")


# ---------------------------------------------------- one step of each recurrent net
def step_inputs(net, B=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(B, net.input_size, generator=g)
    h = [torch.randn(B, net.hidden_size, generator=g)]
    return x, h, torch.tensor([7, 3, 12])


@pytest.mark.parametrize("tta_encoding", [True, False])
@pytest.mark.parametrize("which", ["prior", "posterior"])
def test_prior_and_posterior_step_equal_reference(which, tta_encoding):
    _, vae = make_vae(f"vae.tta_encoding={tta_encoding}")
    net = getattr(vae, which)
    assert isinstance(net, TextDecoder)
    x, h, tta = step_inputs(net)
    mu, logvar, new = net(x, h, tta)
    ref_mu, ref_lv, ref_h = ref_gaussian_step(weights(net), npy(x), npy(h[0]), tta.numpy(), tta_encoding)
    close(new[0], ref_h, "hidden")
    close(mu, ref_mu, "mu")
    close(logvar, ref_lv, "logvar")


@pytest.mark.parametrize("tta_encoding", [True, False])
def test_generator_step_equals_reference(tta_encoding):
    _, vae = make_vae(f"vae.tta_encoding={tta_encoding}")
    net = vae.generator
    assert isinstance(net, TextVAEDecoder)
    x, h, tta = step_inputs(net)
    code, new = net(x, h, tta)
    ref_code, ref_h = ref_generator_step(weights(net), npy(x), npy(h[0]), tta.numpy(), tta_encoding)
    close(new[0], ref_h, "hidden")
    close(code, ref_code, "code")


def test_initial_hidden_states_are_linear_maps_of_the_sentence():
    _, vae = make_vae()
    sent = torch.randn(3, 16, generator=torch.Generator().manual_seed(9))
    for net in (vae.prior, vae.posterior, vae.generator):
        W = weights(net)
        close(net.get_init_hidden(sent)[0], linear(npy(sent), W["z2init.weight"], W["z2init.bias"]), "z2init")


# ------------------------------------------------------------ the whole §4.2 loop
def noise(S, B, Z, seed):
    """The eps the VAE draws with ``generator=torch.Generator().manual_seed(seed)``."""
    return npy(torch.randn(S, B, Z, generator=torch.Generator().manual_seed(seed)))


@pytest.mark.parametrize("teacher_force", [False, True])
@pytest.mark.parametrize("mask", [True, False])
def test_training_forward_equals_reference_loop(teacher_force, mask):
    cfg, vae = make_vae(f"vae.attention_mask={mask}")
    word_emb, pos, cap_len = caption_batch()
    B, S = 3, 4
    codes = torch.randn(B, S, vae.code_dim, generator=torch.Generator().manual_seed(1))
    m_lens = torch.tensor([20, 16, 36])  # tta0 = 5, 4, 9 >= S: the full cropped length sets TTA
    out = vae(word_emb, pos, cap_len, codes, m_lens, teacher_force, generator=torch.Generator().manual_seed(7))
    ref = ref_vae_loop(vae, word_emb, pos, cap_len, m_lens, noise(S, B, cfg.vae.z_dim, 7), codes,
                       teacher_force, mask)
    for key in ("mu_pri", "logvar_pri", "mu_post", "logvar_post", "codes"):
        close(getattr(out, key), ref[key], key)
    close(out.att_weights, ref["att"], "attention weights")  # L' = 7 = L here


@pytest.mark.parametrize("over", [("vae.attention=false",), ("vae.tta_encoding=false",),
                                  ("text.pos_tags=false",), ("text.official_flip=false",)],
                         ids=["no-att", "no-poe", "no-pos", "no-flip"])
def test_training_forward_ablations_equal_reference_loop(over):
    cfg, vae = make_vae(*over)
    word_emb, pos, cap_len = caption_batch()
    B, S = 3, 3
    codes = torch.randn(B, S, vae.code_dim, generator=torch.Generator().manual_seed(1))
    m_lens = torch.tensor([12, 24, 16])
    out = vae(word_emb, pos, cap_len, codes, m_lens, False, generator=torch.Generator().manual_seed(4))
    ref = ref_vae_loop(vae, word_emb, pos, cap_len, m_lens, noise(S, B, cfg.vae.z_dim, 4), codes,
                       use_pos=cfg.text.pos_tags, use_pe=cfg.vae.tta_encoding,
                       attention=cfg.vae.attention, flip=cfg.text.official_flip)
    for key in ("mu_pri", "logvar_pri", "mu_post", "logvar_post", "codes"):
        close(getattr(out, key), ref[key], key)


@pytest.mark.parametrize("mask", [True, False])
def test_generation_equals_reference_loop_with_prior_samples(mask):
    cfg, vae = make_vae(f"vae.attention_mask={mask}")
    word_emb, pos, cap_len = caption_batch(lengths=(5, 4, 3))  # L' = 5 < L = 7
    m_lens = torch.tensor([24, 12, 20])  # 6, 3, 5 steps; compare each item's valid steps
    out = vae.generate(word_emb, pos, cap_len, m_lens, generator=torch.Generator().manual_seed(3))
    S = 6
    ref = ref_vae_loop(vae, word_emb, pos, cap_len, m_lens, noise(S, 3, cfg.vae.z_dim, 3), mask=mask)
    assert out.lengths.tolist() == [6, 3, 5] and out.att_weights.shape == (3, 7, S)
    for b, n in enumerate(out.lengths.tolist()):
        for key in ("mu_pri", "logvar_pri", "codes"):
            close(getattr(out, key)[b, :n], ref[key][b, :n], f"{key}, item {b}")
        close(out.att_weights[b, :5, :n], ref["att"][b, :, :n], f"attention, item {b}")
        assert torch.all(out.att_weights[b, 5:] == 0)  # words past the batch maximum


def test_z_uses_the_standard_deviation_exp_half_logvar():
    """Step 0 by hand from the posterior the VAE returns: with the known eps, the generator's
    input z is mu + eps * exp(logvar / 2); z with std exp(logvar) would give other codes."""
    cfg, vae = make_vae()
    word_emb, pos, cap_len = caption_batch()
    B, S = 3, 2
    codes = torch.randn(B, S, vae.code_dim, generator=torch.Generator().manual_seed(1))
    m_lens = torch.tensor([8, 12, 16])
    eps = noise(S, B, cfg.vae.z_dim, 11)
    out = vae(word_emb, pos, cap_len, codes, m_lens, True, generator=torch.Generator().manual_seed(11))
    mu, lv = npy(out.mu_post[:, 0]), npy(out.logvar_post[:, 0])
    assert np.abs(lv).max() > 0.1  # exp(lv / 2) and exp(lv) differ visibly
    words, sent = ref_text_encoder(weights(vae.text_encoder), npy(word_emb), npy(pos), cap_len.numpy())
    Wg = weights(vae.generator)
    hd = linear(sent, Wg["z2init.weight"], Wg["z2init.bias"])
    att, _ = ref_attention(weights(vae.attention), hd, words, cap_len.numpy())
    prev = np.broadcast_to(npy(vae.start_code), (B, vae.code_dim))
    tta = m_lens.numpy() // 4

    def first_code(z):
        return ref_generator_step(Wg, np.concatenate([prev, att, z], -1), hd, tta)[0]

    close(out.codes[:, 0], first_code(mu + eps[0] * np.exp(0.5 * lv)), "code 0, std exp(logvar/2)")
    assert not np.allclose(npy(out.codes[:, 0]), first_code(mu + eps[0] * np.exp(lv)), atol=1e-3)
