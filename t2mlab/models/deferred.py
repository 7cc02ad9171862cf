"""Weights (and per-sequence tensors) reused at every step of a recurrent loop, with ONE gradient GEMM (speed).

Autograd computes the gradient of a weight used at S time steps as S small GEMMs
(``g_t^T x_t`` with only B rows each) and S full-size in-place additions. For the temporal
VAE's 1024x3072 GRU matrices those additions alone cost about as much as a forward pass.
``DeferredWeight`` keeps the same mathematics and computes ``sum_t g_t^T x_t`` as one
``G^T X`` GEMM over all steps once the backward pass has produced every ``g_t``:

- ``_Alias`` is applied once to the weight before the loop. It is upstream of every step, so
  the autograd engine runs its backward only after all steps' backwards (plain dependency
  order, no scheduling assumption).
- ``_Tap`` is each step's ``x_t @ W^T``: its backward returns the input gradient ``g_t @ W`` as
  usual, stores ``g_t``, and returns no weight gradient; ``_Alias.backward`` then adds
  ``G^T X`` (``DeferredWeight.collect``) for the weight.

Gradients are deferred only while they are recorded; in ``inference_mode`` a call is a plain
product (with the packed weight of ``packed.py``, as every step's product is).
Double backward (gradients of gradients) is not supported; ``retain_graph=True`` is.
The input gradient ``g_t @ W`` is skipped when ``x_t`` needs none (a detached input, such as
the previous code of the autoregressive loop): the same gradients, fewer FLOPs.

``DeferredOperand`` does the same for a per-sequence batched operand X (B, L, N) (the
attention keys and projected values): each step's ``w_t X`` or ``X q_t`` stores its two
factors, and the gradient of X is one ``bmm`` over all steps instead of S outer products
added one by one.

Opt-in bfloat16 (under ``torch.autocast("cpu", dtype=torch.bfloat16)`` only; it changes
numerics, float32 stays the default): the weight is cast ONCE per sequence (autocast would
cast it again at every step, which costs more than the bf16 matmuls save), every step's
matmul runs in bf16, and the weight gradient is returned in the weight's own dtype.
"""

from __future__ import annotations

import torch

from t2mlab.models.packed import PackedWeight


class _Alias(torch.autograd.Function):
    """Identity on a tensor used at every step; its backward adds ``holder.collect()``, the
    gradient of all steps in one GEMM, once every step's backward has run."""

    @staticmethod
    def forward(ctx, x, holder):
        ctx.holder, ctx.dtype = holder, x.dtype
        ctx.set_materialize_grads(False)
        return x.view_as(x)

    @staticmethod
    def backward(ctx, grad):
        total = ctx.holder.collect()
        if total is not None:
            total = total.to(ctx.dtype)  # a bf16 loop's gradient, returned in the tensor's dtype
            grad = total if grad is None else grad + total
        return grad, None


def _attach(x: torch.Tensor, holder) -> tuple[bool, torch.Tensor]:
    """(whether gradients are deferred, the tensor the steps use): aliased when it needs a
    gradient, and cast to an enclosing autocast dtype once per sequence, not once per step."""
    active = torch.is_grad_enabled() and x.requires_grad
    out = _Alias.apply(x, holder) if active else x
    cast = autocast_dtype(x.device.type)
    if cast is not None and x.is_floating_point() and x.dtype != cast:
        out = out.to(cast)
    return active, out


class _Tap(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x, weight, holder, t):
        xc = x.to(weight.dtype)  # no-op in float32; the bf16 copy is kept for the weight gradient
        holder.inputs[t] = xc.detach()
        ctx.holder, ctx.t, ctx.x_dtype = holder, t, x.dtype
        ctx.save_for_backward(weight)
        return holder.matmul(xc)

    @staticmethod
    def backward(ctx, g):
        (weight,) = ctx.saved_tensors
        g = g.to(weight.dtype)
        ctx.holder.grads[ctx.t] = g
        if not ctx.needs_input_grad[0]:
            return None, None, None, None  # detached input: its gradient would be discarded
        return ctx.holder.matmul_t(g).to(ctx.x_dtype), None, None, None


class _OperandTap(torch.autograd.Function):
    """One step's use of X (B, L, N): ``mix`` y = w X (B, N) or ``score`` y = X q (B, L)."""

    @staticmethod
    def forward(ctx, v, x, holder, t, mode):
        vc = v.to(x.dtype)
        ctx.holder, ctx.t, ctx.mode, ctx.v_dtype = holder, t, mode, v.dtype
        ctx.save_for_backward(x, vc)
        if mode == "mix":  # v = w (B, L)
            return torch.bmm(vc.unsqueeze(1), x).squeeze(1)  # (B, N)
        return torch.bmm(x, vc.unsqueeze(-1)).squeeze(-1)  # v = q (B, N) -> (B, L)

    @staticmethod
    def backward(ctx, g):
        x, vc = ctx.saved_tensors
        g = g.to(x.dtype)
        h, t = ctx.holder, ctx.t
        if ctx.mode == "mix":  # dX += w^T g, dw = g X^T
            h.left[t], h.right[t] = vc, g
            dv = torch.bmm(x, g.unsqueeze(-1)).squeeze(-1) if ctx.needs_input_grad[0] else None  # (B, L)
        else:  # dX += g q^T, dq = X^T g
            h.left[t], h.right[t] = g, vc
            dv = torch.bmm(g.unsqueeze(1), x).squeeze(1) if ctx.needs_input_grad[0] else None  # (B, N)
        return (None if dv is None else dv.to(ctx.v_dtype)), None, None, None, None


class DeferredOperand:
    """A per-sequence tensor X (B, L, N) read at every step, with ONE batched gradient GEMM.

    The attention keys (``score``: X q, the word scores) and the attention values pushed
    through the input layers (``mix``: w X) are used at all S steps. Autograd would add S
    outer products into a (B, L, N) gradient one by one; here each step stores its two small
    factors and the gradient is one ``bmm`` over all steps (same mathematics, see the module
    docstring). Inside a bf16 autocast region X is cast once per sequence, not per step.
    """

    def __init__(self, x: torch.Tensor):
        self.left: dict[int, torch.Tensor] = {}
        self.right: dict[int, torch.Tensor] = {}
        self.active, self.x = _attach(x, self)
        self._t = 0

    def collect(self) -> torch.Tensor | None:
        """sum_t left_t right_t^T per batch item as one bmm (B, L, N), or None."""
        steps = sorted(self.left)
        if not steps:
            return None
        left = torch.stack([self.left[t] for t in steps], -1)  # (B, L, S)
        right = torch.stack([self.right[t] for t in steps], 1).to(left.dtype)  # (B, S, N)
        self.left.clear()
        self.right.clear()
        return torch.bmm(left, right)  # (B, L, N)

    def _use(self, v: torch.Tensor, mode: str) -> torch.Tensor:
        if not self.active:
            vc = v.to(self.x.dtype)
            if mode == "mix":
                return torch.bmm(vc.unsqueeze(1), self.x).squeeze(1)
            return torch.bmm(self.x, vc.unsqueeze(-1)).squeeze(-1)
        t, self._t = self._t, self._t + 1
        return _OperandTap.apply(v, self.x, self, t, mode)

    def mix(self, w: torch.Tensor) -> torch.Tensor:
        """w (B, L) -> w X (B, N)."""
        return self._use(w, "mix")

    def score(self, q: torch.Tensor) -> torch.Tensor:
        """q (B, N) -> X q (B, L)."""
        return self._use(q, "score")


def autocast_dtype(device_type: str = "cpu") -> torch.dtype | None:
    """The lower-precision dtype of an enclosing ``torch.autocast`` region, or None."""
    if torch.is_autocast_enabled(device_type):
        return torch.get_autocast_dtype(device_type)
    return None


class DeferredWeight:
    """``W`` for ``x_t @ W^T`` at many steps; call it like a bias-free Linear: ``w(x)``.

    Inside an autocast region the (differentiable) cast to its dtype happens once, here.
    The step matmuls ``x_t W^T`` and ``g_t W`` use copies of W packed once per sequence
    (``packed.PackedWeight``, built on first use), in training and inference alike.
    """

    def __init__(self, weight: torch.Tensor):
        self.inputs: dict[int, torch.Tensor] = {}
        self.grads: dict[int, torch.Tensor] = {}
        self.active, self.weight = _attach(weight, self)
        self._t = 0
        self._packed: PackedWeight | None = None  # for x W^T
        self._packed_t: PackedWeight | None = None  # for g W (the input gradient)

    def matmul(self, x: torch.Tensor) -> torch.Tensor:
        """x (M, K) -> x W^T (M, N), no graph (called in no-grad code and inside ``_Tap``)."""
        if self._packed is None:
            self._packed = PackedWeight(self.weight)
        return self._packed(x)

    def matmul_t(self, g: torch.Tensor) -> torch.Tensor:
        """g (M, N) -> g W (M, K), no graph (the input gradient in ``_Tap.backward``)."""
        if self._packed_t is None:
            self._packed_t = PackedWeight(self.weight.t())
        return self._packed_t(g)

    def collect(self) -> torch.Tensor | None:
        """sum_t g_t^T x_t as one GEMM (N, K), or None if no step reached the loss."""
        steps = sorted(self.grads)
        if not steps:
            return None
        G = torch.cat([self.grads[t] for t in steps])  # (S*B, N)
        X = torch.cat([self.inputs[t] for t in steps]).to(G.dtype)  # (S*B, K)
        self.grads.clear()  # inputs stay (freed with the graph), so retain_graph=True still works
        return G.t() @ X  # (N, K)

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        if not self.active:  # the weight needs no gradient; PackedWeight keeps x's graph
            return self.matmul(x.to(self.weight.dtype))
        t, self._t = self._t, self._t + 1
        return _Tap.apply(x, self.weight, self, t)


def gru_cell(x: torch.Tensor, h: torch.Tensor, w_ih, w_hh, b_ih: torch.Tensor,
             b_hh: torch.Tensor) -> torch.Tensor:
    """``nn.GRUCell`` written out (gate order r, z, n as PyTorch), with callable weights.

    Not ``torch.compile``d: compiled, the gate maths measured slower than eager at paper size
    on the CPU (README, Speed).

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
