"""Weights reused at every step of a recurrent loop, with ONE weight-gradient GEMM (speed).

Autograd computes the gradient of a weight used at S time steps as S small GEMMs
(``g_t^T x_t`` with only B rows each) and S full-size in-place additions. For the temporal
VAE's 1024x3072 GRU matrices those additions alone cost about as much as a forward pass.
``DeferredWeight`` keeps the same mathematics and computes ``sum_t g_t^T x_t`` as one
``G^T X`` GEMM over all steps once the backward pass has produced every ``g_t``:

- ``_Alias`` is applied once to the weight before the loop. It is upstream of every step, so
  the autograd engine runs its backward only after all steps' backwards (plain dependency
  order, no scheduling assumption).
- ``_Tap`` is each step's ``x_t @ W^T``: its backward returns the input gradient ``g_t @ W`` as
  usual, stores ``g_t``, and returns no weight gradient; ``_Alias.backward`` then returns
  ``G^T X`` for the weight.

Only used while gradients are recorded; in ``inference_mode`` the plain ``F.linear`` runs.
Double backward (gradients of gradients) is not supported; ``retain_graph=True`` is.
The input gradient ``g_t @ W`` is skipped when ``x_t`` needs none (a detached input, such as
the previous code of the autoregressive loop): the same gradients, fewer FLOPs.

Opt-in bfloat16 (under ``torch.autocast("cpu", dtype=torch.bfloat16)`` only; it changes
numerics, float32 stays the default): the weight is cast ONCE per sequence (autocast would
cast it again at every step, which costs more than the bf16 matmuls save), every step's
matmul runs in bf16, and the weight gradient is returned in the weight's own dtype.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


class _Alias(torch.autograd.Function):
    @staticmethod
    def forward(ctx, weight, holder):
        ctx.holder, ctx.dtype = holder, weight.dtype
        ctx.set_materialize_grads(False)
        return weight.view_as(weight)

    @staticmethod
    def backward(ctx, grad):
        h = ctx.holder
        steps = sorted(h.grads)
        if steps:
            G = torch.cat([h.grads[t] for t in steps])  # (S*B, N)
            X = torch.cat([h.inputs[t] for t in steps]).to(G.dtype)  # (S*B, K)
            total = G.t() @ X  # (N, K): every step's weight gradient in one GEMM
            total = total.to(ctx.dtype)  # a bf16 loop's gradient, returned in the weight's dtype
            grad = total if grad is None else grad + total
        h.grads.clear()  # inputs stay (freed with the graph), so retain_graph=True still works
        return grad, None


class _Tap(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x, weight, holder, t):
        xc = x.to(weight.dtype)  # no-op in float32; the bf16 copy is kept for the weight gradient
        holder.inputs[t] = xc.detach()
        ctx.holder, ctx.t, ctx.x_dtype = holder, t, x.dtype
        ctx.save_for_backward(weight)
        return F.linear(xc, weight)

    @staticmethod
    def backward(ctx, g):
        (weight,) = ctx.saved_tensors
        g = g.to(weight.dtype)
        ctx.holder.grads[ctx.t] = g
        if not ctx.needs_input_grad[0]:
            return None, None, None, None  # detached input: its gradient would be discarded
        return (g @ weight).to(ctx.x_dtype), None, None, None


def autocast_dtype(device_type: str = "cpu") -> torch.dtype | None:
    """The lower-precision dtype of an enclosing ``torch.autocast`` region, or None."""
    if torch.is_autocast_enabled(device_type):
        return torch.get_autocast_dtype(device_type)
    return None


class DeferredWeight:
    """``W`` for ``x_t @ W^T`` at many steps; call it like a bias-free Linear: ``w(x)``.

    Inside an autocast region the (differentiable) cast to its dtype happens once, here.
    """

    def __init__(self, weight: torch.Tensor):
        self.inputs: dict[int, torch.Tensor] = {}
        self.grads: dict[int, torch.Tensor] = {}
        self.active = torch.is_grad_enabled() and weight.requires_grad
        self.weight = _Alias.apply(weight, self) if self.active else weight
        cast = autocast_dtype(weight.device.type)
        if cast is not None and weight.is_floating_point() and weight.dtype != cast:
            self.weight = self.weight.to(cast)  # once per sequence, not once per step
        self._t = 0

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        if not self.active:
            return F.linear(x.to(self.weight.dtype), self.weight)
        t, self._t = self._t, self._t + 1
        return _Tap.apply(x, self.weight, self, t)

    def t(self) -> torch.Tensor:  # for code that wants the plain matrix
        return self.weight.t()


def gru_cell(x: torch.Tensor, h: torch.Tensor, w_ih, w_hh, b_ih: torch.Tensor,
             b_hh: torch.Tensor) -> torch.Tensor:
    """``nn.GRUCell`` written out (gate order r, z, n as PyTorch), with callable weights.

    Shapes: x (B, H_in), h (B, H) -> (B, H).
    """
    gi = w_ih(x) + b_ih  # (B, 3H)
    gh = w_hh(h) + b_hh  # (B, 3H)
    i_r, i_z, i_n = gi.chunk(3, dim=1)
    h_r, h_z, h_n = gh.chunk(3, dim=1)
    r = torch.sigmoid(i_r + h_r)
    z = torch.sigmoid(i_z + h_z)
    n = torch.tanh(i_n + r * h_n)
    return n + z * (h - n)  # = (1 - z) * n + z * h
