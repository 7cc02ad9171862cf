"""Weights packed once per sequence for the recurrent loop's small-batch matmuls (speed).

At every step the temporal VAE multiplies B = 32 rows by the same weights (the GRU
matrices are 3072 x 1024 at paper size). A BLAS call re-lays the weight out into its
kernel's blocked format inside every call; with only 32 rows that re-layout costs about a
third of the call (3072 x 1024, one thread of the project's Intel Xeon, measured: 2.36 ms
plain, 1.50 ms pre-packed in float32; bf16 0.58 vs 0.37 ms, each product repeated on one
weight). ``PackedWeight`` packs a weight once, for the batch size of the first call, and
reuses the packed copy at every step of the sequence. In the loop, where six such weights
take turns and memory traffic dominates, the Xeon gained less: 1.05-1.16x on a
paper-size training step, 1.09-1.16x on a generated batch (``python -m t2mlab bench``:
``packing_speedup``).

Same mathematics: float32 products summed in float32 (or bf16 products summed in float32
under the opt-in bf16 precision), only the blocking of the sums differs, so results agree
with ``F.linear`` to rounding (about 1e-6 relative), not bit for bit.

The packed GEMMs are MKL's or oneDNN's, reached through PyTorch's operator registry
(``torch.ops.mkl._mkl_linear`` and ``torch.ops.mkldnn._linear_pointwise``, the operators
``torch.compile``'s CPU freezing pass emits). bfloat16 always uses oneDNN. For float32 the
backend follows the CPU's vendor (``default_backend``), fixed for the machine so that the same
seed gives the same numbers on it: MKL on Intel CPUs, oneDNN elsewhere. MKL takes slower code
paths on other vendors' CPUs: on the 2-core AMD EPYC (Zen 2) this project also ran on, two
threads, MKL's packed SGEMM ran a 32 x 1024 -> 3072 product at 34 GFLOP/s and oneDNN at
61 (plain ``F.linear``, i.e. MKL, 34); there MKL packing made the training step slower
(x0.94) and oneDNN packing faster (x1.35, 8.39 -> 6.23 s; generation 2.22 -> 1.62 s).
(Sending the deferred weight-gradient GEMMs, ``DeferredWeight.collect``'s (3072 x 1568) @
(1568 x 1024), through oneDNN as well measured 62 -> 81-87 GFLOP/s alone but no gain inside
the step: oneDNN copies the transposed operand, and the profile's GEMM time moved, not shrank,
so they stay with ``@``.) The private operators are probed once per backend and
dtype; where they are missing (a build without MKL/oneDNN, another torch version) or fail,
or off the CPU, ``F.linear`` runs, with identical results to unpacked code.
``weight_packing(False)`` turns packing off (the benchmark's comparison, tests);
``weight_packing(backend=...)`` picks the float32 backend (tests, the benchmark).

Memory: the packed copies live for one sequence (freed with the autograd graph); at paper
size they add 406 MB to a training step (forward and transposed layouts) and 144 MB to a
generated batch (measured).
"""

from __future__ import annotations

import contextlib
import platform
from collections.abc import Iterator

import torch
import torch.nn.functional as F

from t2mlab.errors import T2MLabError
from t2mlab.provenance import cpuinfo

# weights with fewer elements are not packed. Packing pays where the GEMM is memory-bound
# (paper size: the VAE training step 4.80 -> 4.53 s, generation 1.32 -> 1.01 s, medians of
# 5 interleaved runs, one thread); at lab size (256-wide GRUs, 768 x 256 = 196,608
# elements) it measured no gain (0.538 s unpacked vs 0.573 s packed CPU time per step,
# medians of 12), so the lab and smoke presets keep their unpacked, bit-identical numbers.
MIN_ELEMENTS = 1 << 18
# nor for fewer rows: 3072 x 1024 float32, one thread, measured: 1 row 0.48 ms plain vs
# 0.49 ms packed (and 16 ms to pack), 4 rows 0.93 vs 0.63 ms, 8 rows 1.39 vs 0.64 ms
MIN_ROWS = 4

BACKENDS = ("mkl", "onednn")

_state = {"enabled": True, "min_elements": MIN_ELEMENTS, "backend": None}  # None: default_backend()
_probed: dict[tuple[str, torch.dtype], bool] = {}


def cpu_vendor() -> str:
    """The CPU's vendor string (``GenuineIntel``, ``AuthenticAMD``, ...), or '' if unknown."""
    return cpuinfo("vendor_id") or ("GenuineIntel" if "intel" in platform.processor().lower() else "")


def default_backend() -> str:
    """The float32 packed-GEMM backend of this machine: "mkl" on Intel CPUs, else "onednn"."""
    return "mkl" if cpu_vendor() == "GenuineIntel" else "onednn"


def backend() -> str:
    """The float32 backend in use now (``weight_packing(backend=...)`` or ``default_backend``)."""
    return _state["backend"] or default_backend()


@contextlib.contextmanager
def weight_packing(enabled: bool = True, min_elements: int | None = None,
                   backend: str | None = None) -> Iterator[None]:
    """Turn packing on or off (and optionally change the size threshold or the float32
    backend, one of ``BACKENDS``) inside the block."""
    if backend is not None and backend not in BACKENDS:
        raise T2MLabError(f"unknown packing backend {backend!r}; choose one of {BACKENDS}")
    old = dict(_state)
    _state["enabled"] = bool(enabled)
    if min_elements is not None:
        _state["min_elements"] = int(min_elements)
    if backend is not None:
        _state["backend"] = backend
    try:
        yield
    finally:
        _state.update(old)


def _kind(dtype: torch.dtype) -> str:
    """The backend that multiplies ``dtype``: float32 follows ``backend()``, bf16 is oneDNN's."""
    return backend() if dtype == torch.float32 else "onednn"


def _pack(weight: torch.Tensor, rows: int, kind: str) -> torch.Tensor:
    """weight (N, K) -> the packed copy for ``x @ weight^T`` with ``rows`` rows."""
    if kind == "mkl":
        return torch.ops.mkl._mkl_reorder_linear_weight(weight, rows)
    return torch.ops.mkldnn._reorder_linear_weight(weight, rows)


def _packed_linear(x: torch.Tensor, packed: torch.Tensor, weight: torch.Tensor, rows: int,
                   kind: str) -> torch.Tensor:
    if kind == "mkl":
        return torch.ops.mkl._mkl_linear(x, packed, weight, None, rows)
    return torch.ops.mkldnn._linear_pointwise(x, packed, None, "none", [], "")


def packing_available(dtype: torch.dtype, kind: str | None = None) -> bool:
    """Whether this torch build's packed GEMM for ``dtype`` (on backend ``kind``, by default
    the one in use) runs and agrees with F.linear."""
    kind = kind or _kind(dtype)
    if (kind, dtype) not in _probed:
        ok = False
        if dtype == torch.float32 or (dtype == torch.bfloat16 and kind == "onednn"):
            try:
                with torch.no_grad():
                    w = torch.arange(12.0).reshape(4, 3).to(dtype) / 8  # exact in bf16 too
                    x = torch.ones(2, 3, dtype=dtype)
                    y = _packed_linear(x, _pack(w, 2, kind), w, 2, kind)
                    ok = bool(torch.equal(y.float(), F.linear(x, w).float()))
            except (RuntimeError, AttributeError, NotImplementedError):
                ok = False
        _probed[kind, dtype] = ok
    return _probed[kind, dtype]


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
        self._kind = _kind(self.weight.dtype)  # fixed when built, with the probe that enabled it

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
            self._packed = _pack(w.contiguous(), self._rows, self._kind)
        if x.shape[0] != self._rows:
            return F.linear(x, w)
        return _packed_linear(x.contiguous(), self._packed, w, self._rows, self._kind)

