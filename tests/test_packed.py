"""Weights packed once per sequence (t2mlab.models.packed): the same products as F.linear to
rounding, plain F.linear wherever packing does not apply, and the temporal VAE's values,
gradients and samples unchanged (to float32 rounding) when its loop runs on packed weights."""

import pytest
import torch
import torch.nn.functional as F

from t2mlab.config import preset
from t2mlab.models import build_temporal_vae, kl_divergence
from t2mlab.models import packed
from t2mlab.models.packed import PackedWeight, packing_available, weight_packing

torch.set_num_threads(1)


def needs(dtype, kind=None):
    if not packing_available(dtype, kind):
        pytest.skip(f"this torch build has no packed {dtype} GEMM on {kind or 'this machine'}'s "
                    "backend (MKL/oneDNN; oneDNN's bf16 needs AVX-512); F.linear runs instead")


def count_packs(monkeypatch, kinds=None):
    calls = []
    real = packed._pack

    def counting(weight, rows, kind):
        calls.append(tuple(weight.shape))
        if kinds is not None:
            kinds.append(kind)
        return real(weight, rows, kind)

    monkeypatch.setattr(packed, "_pack", counting)
    return calls


@pytest.mark.parametrize("dtype, kind, tol", [(torch.float32, "mkl", 1e-5), (torch.float32, "onednn", 1e-5),
                                             (torch.bfloat16, "onednn", 1e-2)])
def test_packed_weight_matches_f_linear_and_packs_once(monkeypatch, dtype, kind, tol):
    needs(dtype, kind)
    kinds = []
    calls = count_packs(monkeypatch, kinds)
    g = torch.Generator().manual_seed(0)
    w = torch.randn(768, 512, generator=g).to(dtype)
    with weight_packing(True, backend=kind):
        pw = PackedWeight(w)
    assert pw.enabled
    for _ in range(3):
        x = torch.randn(32, 512, generator=g).to(dtype)
        y = pw(x)
        assert y.dtype == dtype and y.shape == (32, 768)
        torch.testing.assert_close(y.float(), F.linear(x, w).float(), rtol=tol, atol=tol * 10)
    assert calls == [(768, 512)] and kinds == [kind]  # packed once, by the backend it was built with
    x5 = torch.randn(5, 512, generator=g).to(dtype)  # another row count: plain F.linear
    assert torch.equal(pw(x5), F.linear(x5, w))
    assert calls == [(768, 512)]


def test_transposed_view_packs_for_the_input_gradient():
    needs(torch.float32)
    g = torch.Generator().manual_seed(1)
    w = torch.randn(768, 512, generator=g)
    grad_out = torch.randn(32, 768, generator=g)
    torch.testing.assert_close(PackedWeight(w.t())(grad_out), grad_out @ w, rtol=1e-5, atol=1e-4)


def test_no_packing_where_it_does_not_apply():
    w = torch.randn(768, 512)
    x = torch.randn(32, 512)
    with weight_packing(False):
        assert not PackedWeight(w).enabled
    assert not PackedWeight(torch.randn(16, 48)).enabled  # below MIN_ELEMENTS (smoke sizes)
    assert not PackedWeight(w.double()).enabled  # no packed float64 GEMM
    with weight_packing(True, min_elements=0):
        assert PackedWeight(torch.randn(16, 48)).enabled == packing_available(torch.float32)
    assert packed._state["min_elements"] == packed.MIN_ELEMENTS  # the block restored it
    # an input that records a graph gets plain F.linear, so its gradient stays correct
    xg = x.clone().requires_grad_(True)
    PackedWeight(w)(xg).sum().backward()
    torch.testing.assert_close(xg.grad, w.sum(0).expand(32, -1), rtol=1e-4, atol=1e-4)


def test_probe_failure_falls_back_to_f_linear(monkeypatch):
    monkeypatch.setattr(packed, "_probed", {(packed.backend(), torch.float32): False})
    w, x = torch.randn(768, 512), torch.randn(32, 512)
    pw = PackedWeight(w)
    assert not pw.enabled and torch.equal(pw(x), F.linear(x, w))


def test_default_backend_follows_the_cpu_vendor(monkeypatch):
    for vendor, kind in (("GenuineIntel", "mkl"), ("AuthenticAMD", "onednn"), ("", "onednn")):
        monkeypatch.setattr(packed, "cpu_vendor", lambda v=vendor: v)
        assert packed.default_backend() == kind == packed.backend()
        with weight_packing(backend="mkl" if kind == "onednn" else "onednn"):
            assert packed.backend() != kind
        assert packed.backend() == kind  # the block restored it
    with pytest.raises(ValueError, match="unknown packing backend 'blas'"):
        with weight_packing(backend="blas"):
            pass


def _vae_and_batch():
    torch.manual_seed(0)
    vae = build_temporal_vae(preset("smoke"))
    with torch.no_grad():
        vae.start_code.normal_()
    g = torch.Generator().manual_seed(2)
    B, L, S = 4, 6, 5
    word_emb = torch.randn(B, L, 300, generator=g)
    pos = torch.zeros(B, L, 15)
    pos[..., 3] = 1
    cap_len = torch.tensor([6, 4, 5, 6])
    codes = torch.randn(B, S, vae.code_dim, generator=g)
    m_lens = torch.tensor([20, 24, 28, 20])
    return vae, (word_emb, pos, cap_len), codes, m_lens


@pytest.mark.parametrize("kind", packed.BACKENDS)
@pytest.mark.parametrize("teacher_force", [False, True])
def test_vae_loop_on_packed_weights_keeps_values_and_gradients(monkeypatch, teacher_force, kind):
    needs(torch.float32, kind)
    vae, (word_emb, pos, cap_len), codes, m_lens = _vae_and_batch()

    def run():
        vae.zero_grad()
        o = vae(word_emb, pos, cap_len, codes, m_lens, teacher_force, generator=torch.Generator().manual_seed(7))
        loss = o.codes.square().sum() + kl_divergence(o.mu_post, o.logvar_post, o.mu_pri, o.logvar_pri)
        loss.backward()
        return o, {n: p.grad.clone() for n, p in vae.named_parameters() if p.grad is not None}

    ref, g_ref = run()  # smoke widths are below MIN_ELEMENTS: unpacked
    kinds = []
    calls = count_packs(monkeypatch, kinds)
    with weight_packing(True, min_elements=0, backend=kind):
        out, g_out = run()
    assert len(calls) >= 6 and set(kinds) == {kind}  # GRU weights of three nets, forward and transposed
    for key in ("codes", "mu_pri", "logvar_pri", "mu_post", "logvar_post"):
        torch.testing.assert_close(getattr(out, key), getattr(ref, key), rtol=1e-4, atol=1e-5)
    assert g_out.keys() == g_ref.keys()
    for n in g_ref:
        torch.testing.assert_close(g_out[n], g_ref[n], rtol=1e-3, atol=1e-5, msg=n)


def test_generation_on_packed_weights_matches_the_plain_loop(monkeypatch):
    needs(torch.float32)
    vae, (word_emb, pos, cap_len), _, m_lens = _vae_and_batch()
    vae.eval()
    calls = count_packs(monkeypatch)
    with torch.inference_mode(), weight_packing(True, min_elements=0):
        out = vae.generate(word_emb, pos, cap_len, m_lens, generator=torch.Generator().manual_seed(3))
        ref = vae.plain_loop(word_emb, pos, cap_len, m_lens, generator=torch.Generator().manual_seed(3))
    assert calls  # the fast loop packed its weights; plain_loop (nn.GRUCell) never does
    torch.testing.assert_close(out.codes, ref.codes, rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(out.att_weights, ref.att_weights, rtol=1e-4, atol=1e-6)


def test_matrix_vector_products_are_not_packed(monkeypatch):
    needs(torch.float32)
    calls = count_packs(monkeypatch)
    w = torch.randn(768, 512)
    pw = PackedWeight(w)
    x1 = torch.randn(1, 512)
    assert torch.equal(pw(x1), F.linear(x1, w))
    x32 = torch.randn(32, 512)
    assert torch.equal(pw(x32), F.linear(x32, w))  # decided at the first call: stays unpacked
    assert calls == [] and not pw.enabled


def test_bf16_loop_on_packed_weights_stays_close_to_the_unpacked_bf16_loop(monkeypatch):
    needs(torch.bfloat16)
    vae, (word_emb, pos, cap_len), codes, m_lens = _vae_and_batch()

    def run():
        vae.zero_grad()
        with torch.autocast("cpu", dtype=torch.bfloat16):
            o = vae(word_emb, pos, cap_len, codes, m_lens, False, generator=torch.Generator().manual_seed(7))
        o.codes.float().square().sum().backward()
        return o.codes.float(), vae.generator.gru[0].weight_hh.grad.clone()

    ref, g_ref = run()
    calls = count_packs(monkeypatch)
    with weight_packing(True, min_elements=0):
        out, g_out = run()
    assert calls
    assert g_out.dtype == torch.float32  # gradients come back in the weights' dtype
    torch.testing.assert_close(out, ref, rtol=3e-2, atol=3e-2)
    torch.testing.assert_close(g_out, g_ref, rtol=5e-2, atol=5e-2)
