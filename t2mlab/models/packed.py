"""Weights packed once per sequence for the recurrent loop's small-batch matmuls (speed).

At every step the temporal VAE multiplies B = 32 rows by the same weights (the GRU
matrices are 3072 x 1024 at paper size). A BLAS call re-lays the weight out into its
kernel's blocked format inside every call; with only 32 rows that re-layout costs about a
third of the call (3072 x 1024, one thread, measured: 2.36 ms plain, 1.50 ms pre-packed in
float32; bf16 0.58 vs 0.37 ms, each product repeated on one weight). ``PackedWeight`` packs
a weight once, for the batch size of the first call, and reuses the packed copy at every
step of the sequence. In the loop, where six such weights take turns and memory traffic
dominates, the gain is smaller: 1.05-1.16x on a paper-size training step, 1.09-1.16x on a
generated batch (``python -m t2mlab bench``: ``packing_speedup``).

Same mathematics: float32 products summed in float32 (or bf16 products summed in float32
under the opt-in bf16 precision), only the blocking of the sums differs, so results agree
with ``F.linear`` to rounding (about 1e-6 relative), not bit for bit.

The packed GEMMs are MKL's (float32) and oneDNN's (bfloat16), reached through PyTorch's
operator registry (``torch.ops.mkl._mkl_linear`` and ``torch.ops.mkldnn._linear_pointwise``,
the operators ``torch.compile``'s CPU freezing pass emits). They are private, so they are
probed once per dtype; where they are missing (a build without MKL/oneDNN, another torch
version) or fail, or off the CPU, ``F.linear`` runs, with identical results to unpacked code.
``weight_packing(False)`` turns packing off (the benchmark's comparison, tests).

Memory: the packed copies live for one sequence (freed with the autograd graph); at paper
size they add 406 MB to a training step (forward and transposed layouts) and 144 MB to a
generated batch (measured).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch
import torch.nn.functional as F

# weights with fewer elements are not packed. Packing pays where the GEMM is memory-bound
# (paper size: the VAE training step 4.80 -> 4.53 s, generation 1.32 -> 1.01 s, medians of
# 5 interleaved runs, one thread); at lab size (256-wide GRUs, 768 x 256 = 196,608
# elements) it measured no gain (0.538 s unpacked vs 0.573 s packed CPU time per step,
# medians of 12), so the lab and smoke presets keep their unpacked, bit-identical numbers.
MIN_ELEMENTS = 1 << 18
# nor for fewer rows: 3072 x 1024 float32, one thread, measured: 1 row 0.48 ms plain vs
# 0.49 ms packed (and 16 ms to pack), 4 rows 0.93 vs 0.63 ms, 8 rows 1.39 vs 0.64 ms
MIN_ROWS = 4

_state = {"enabled": True, "min_elements": MIN_ELEMENTS}
_probed: dict[torch.dtype, bool] = {}


@contextlib.contextmanager
def weight_packing(enabled: bool = True, min_elements: int | None = None) -> Iterator[None]:
    """Turn packing on or off (and optionally change the size threshold) inside the block."""
    old = dict(_state)
    _state["enabled"] = bool(enabled)
    if min_elements is not None:
        _state["min_elements"] = int(min_elements)
    try:
        yield
    finally:
        _state.update(old)


def _pack(weight: torch.Tensor, rows: int) -> torch.Tensor:
    """weight (N, K) -> the packed copy for ``x @ weight^T`` with ``rows`` rows."""
    if weight.dtype == torch.float32:
        return torch.ops.mkl._mkl_reorder_linear_weight(weight, rows)
    return torch.ops.mkldnn._reorder_linear_weight(weight, rows)


def _packed_linear(x: torch.Tensor, packed: torch.Tensor, weight: torch.Tensor, rows: int) -> torch.Tensor:
    if weight.dtype == torch.float32:
        return torch.ops.mkl._mkl_linear(x, packed, weight, None, rows)
    return torch.ops.mkldnn._linear_pointwise(x, packed, None, "none", [], "")


def packing_available(dtype: torch.dtype) -> bool:
    """Whether this torch build's packed GEMM for ``dtype`` runs and agrees with F.linear."""
    if dtype not in _probed:
        ok = False
        if dtype in (torch.float32, torch.bfloat16):
            try:
                with torch.no_grad():
                    w = torch.arange(12.0).reshape(4, 3).to(dtype) / 8  # exact in bf16 too
                    x = torch.ones(2, 3, dtype=dtype)
                    y = _packed_linear(x, _pack(w, 2), w, 2)
                    ok = bool(torch.equal(y.float(), F.linear(x, w).float()))
            except (RuntimeError, AttributeError, NotImplementedError):
                ok = False
        _probed[dtype] = ok
    return _probed[dtype]


def worth_packing(weight: torch.Tensor) -> bool:
    """Whether ``PackedWeight(weight)`` would pack (CPU, float32/bf16, big enough, enabled)."""
    return (_state["enabled"] and weight.device.type == "cpu" and weight.dim() == 2
            and weight.numel() >= _state["min_elements"] and packing_available(weight.dtype))


class PackedWeight:
    """``x @ W^T`` for many calls with the same W (N, K) and the same number of rows.

    For no-grad use (inference, or inside an autograd Function such as ``deferred._Tap``):
    the weight is read detached at construction, so do not change it while the object is
    in use (the loop builds a new one per sequence, before any optimiser step). Calls
    with another row count or dtype, or a graph-recording input, run plain ``F.linear``, and
    a weight first called with fewer than ``MIN_ROWS`` rows is never packed.
    """

    def __init__(self, weight: torch.Tensor):
        self.weight = weight.detach()
        self.enabled = worth_packing(self.weight)
        self._packed: torch.Tensor | None = None
        self._rows = -1

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        """x (M, K) -> (M, N)."""
        w = self.weight
        if (not self.enabled or x.dim() != 2 or x.dtype != w.dtype
                or (x.requires_grad and torch.is_grad_enabled())):  # the packed ops have no autograd
            return F.linear(x, w)
        if self._packed is None:
            if x.shape[0] < MIN_ROWS:  # a matrix-vector product: packing does not pay
                self.enabled = False
                return F.linear(x, w)
            self._rows = x.shape[0]
            self._packed = _pack(w.contiguous(), self._rows)
        if x.shape[0] != self._rows:
            return F.linear(x, w)
        return _packed_linear(x.contiguous(), self._packed, w, self._rows)

