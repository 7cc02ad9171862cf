"""Training-loop utilities shared by the three stages: state, seeds, logs, budgets, resume.

What makes a stage resumable to the bit (kill it mid-stage, rerun, and the final weights
equal an uninterrupted run's):

- the data order and every sample's random draws are functions of (seed, epoch, index)
  (``t2mlab.train.dataset``), so the loader is rebuilt at (epoch, batch) from two integers;
- per-step randomness (the teacher-forcing coin, the VAE's reparameterisation noise) comes
  from ``step_generator(seed, stage, step)``, a fresh ``torch.Generator`` per step;
- what remains global (dropout in the autoencoder) is covered by saving and restoring the
  python / numpy / torch RNG states with the checkpoint;
- models, optimisers, progress counters, curriculum state and the partial loss-log window
  go into one ``checkpoint.pt`` written atomically; ``losses.csv`` is cut back to the
  checkpoint's step on resume.

``StageStopped`` is what a ``hook`` raises to simulate an interruption in tests; a
``KeyboardInterrupt`` behaves the same (the last checkpoint survives).
"""

from __future__ import annotations

import csv
import io
import math
import random
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from t2mlab.checkpoint import load_checkpoint, save_checkpoint, train_command
from t2mlab.errors import T2MLabError, warn
from t2mlab.io import write_text

CHECKPOINT_FORMAT = "t2mlab-stage-1"
STAGES = ("autoencoder", "length", "vae")


class StageStopped(Exception):
    """Raised by a hook to stop training after a step (an interruption, for tests)."""


# ------------------------------------------------------------------------------- seeding
def mix_seed(*parts) -> int:
    """A 63-bit seed from integers and strings (SeedSequence hashing; stable across runs)."""
    ints = []
    for p in parts:
        if isinstance(p, str):
            ints.extend(p.encode())
            ints.append(256)
        else:
            ints.append(int(p) & 0xFFFFFFFF)
    return int(np.random.SeedSequence(ints).generate_state(1, np.uint64)[0] >> np.uint64(1))


def step_generator(seed: int, stage: str, step: int | str, kind: str = "train") -> torch.Generator:
    """The torch.Generator of one step: teacher-forcing coin and posterior noise draw from it."""
    return torch.Generator().manual_seed(mix_seed(seed, stage, kind, step))


def seed_everything(seed: int) -> None:
    """Seed python, numpy and torch's global RNGs (only dropout reads them here)."""
    random.seed(seed)
    np.random.seed(seed & 0xFFFFFFFF)
    torch.manual_seed(seed)


def rng_state() -> dict:
    """Global RNG states as checkpoint-safe values (tensors, lists).

    Where CUDA is available its generators are saved too (``"cuda"``, one state per device):
    on a GPU, dropout draws from them.
    """
    np_state = np.random.get_state()
    py_state = random.getstate()
    state = {
        "torch": torch.get_rng_state(),
        "numpy": {"keys": torch.from_numpy(np_state[1].astype(np.int64)), "pos": int(np_state[2]),
                  "has_gauss": int(np_state[3]), "gauss": float(np_state[4])},
        "python": [py_state[0], list(py_state[1]), py_state[2]],
    }
    if torch.cuda.is_available():
        state["cuda"] = list(torch.cuda.get_rng_state_all())
    return state


def set_rng_state(state: dict) -> None:
    """Restore ``rng_state()``'s states. CUDA states are restored where the same number of
    devices is available (a checkpoint from a GPU resumed on a CPU cannot replay GPU draws)."""
    torch.set_rng_state(state["torch"])
    cuda = state.get("cuda")
    if cuda is not None and torch.cuda.is_available() and len(cuda) == torch.cuda.device_count():
        torch.cuda.set_rng_state_all(cuda)
    n = state["numpy"]
    np.random.set_state(("MT19937", n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"], n["gauss"]))
    p = state["python"]
    random.setstate((p[0], tuple(p[1]), p[2]))


# ---------------------------------------------------------------------- non-finite loss
def check_finite_loss(stage: str, step: int, values: dict, run_dir: Path) -> None:
    """Stop a stage whose training loss became NaN or inf, before it is checkpointed or marked DONE."""
    loss = values.get("loss")
    if loss is not None and not math.isfinite(loss):
        raise T2MLabError(
            f"the {stage} training loss became {loss} at step {step}, so the stage stopped without saving the "
            f"broken weights; lower {stage}.lr or check the data (`python -m t2mlab data check DIR`), then train "
            f"into a new --out or delete {Path(run_dir) / stage} and rerun")


# ------------------------------------------------------------------------------- budgets
def budget_left(step: int, max_steps: int) -> bool:
    """True while ``step`` is below ``max_steps`` (0 = unbounded)."""
    return max_steps <= 0 or step < max_steps


def clip_per_network(nets: dict, clip: float) -> None:
    """``clip_grad_norm_`` separately for each network, as the official trainers (§5.4)."""
    if clip and clip > 0:
        for net in nets.values():
            torch.nn.utils.clip_grad_norm_(net.parameters(), clip)


def optimisation_step(loss: torch.Tensor, optimizers: dict, clip_nets: dict | None = None, clip: float = 0.0) -> None:
    """One update of every stage (and of the bench's timed steps): zero the gradients, backward,
    clip each of ``clip_nets`` to ``clip`` (``clip_per_network``; none by default), step every optimiser."""
    for opt in optimizers.values():
        opt.zero_grad(set_to_none=True)
    loss.backward()
    if clip_nets is not None:
        clip_per_network(clip_nets, clip)
    for opt in optimizers.values():
        opt.step()


# ----------------------------------------------------------------------------- loss log
class LossLog:
    """``losses.csv`` of one stage: one row per ``log_every`` training steps (window means)
    and one row per validation; columns fixed at creation.

    The window's running sums are part of the checkpoint (``state``/``load_state``), and
    ``truncate(step)`` drops rows written after the checkpoint, so a resumed run writes the
    same file as an uninterrupted one.
    """

    def __init__(self, path: Path, columns: list[str], log_every: int):
        self.path = Path(path)
        self.columns = ["step", "epoch", "length", "split"] + columns
        self.log_every = max(1, int(log_every))
        self.sums: dict[str, float] = {}
        self.count = 0
        self.rows: list[dict] = []
        self._rows_at_checkpoint: int | None = None  # set by load_state
        if self.path.is_file():
            self.rows = list(csv.DictReader(io.StringIO(self.path.read_text())))

    def state(self) -> dict:
        return {"sums": dict(self.sums), "count": self.count, "rows": len(self.rows)}

    def load_state(self, state: dict) -> None:
        self.sums = {k: float(v) for k, v in state.get("sums", {}).items()}
        self.count = int(state.get("count", 0))
        self._rows_at_checkpoint = state.get("rows")

    def truncate(self, step: int) -> None:
        """Keep the rows the checkpoint covers: as many as it recorded (a validation row of the
        checkpoint's own step written after it is dropped too, so the resumed run's validation
        does not write it twice), or, for a checkpoint without that count, the rows of steps <= ``step``."""
        n = self._rows_at_checkpoint
        self.rows = self.rows[: int(n)] if n is not None else [r for r in self.rows if int(r["step"]) <= step]
        self.flush()

    def reset(self) -> None:
        self.rows, self.sums, self.count = [], {}, 0
        self.flush()

    def add_train(self, step: int, epoch: int, length, values: dict) -> dict | None:
        """Accumulate one step; return (and write) the window means every ``log_every`` steps."""
        for k, v in values.items():
            self.sums[k] = self.sums.get(k, 0.0) + float(v)
        self.count += 1
        if self.count < self.log_every:
            return None
        means = {k: v / self.count for k, v in self.sums.items()}
        self.sums, self.count = {}, 0
        self._row(step, epoch, length, "train", means)
        return means

    def add_val(self, step: int, epoch: int, length, values: dict) -> None:
        self._row(step, epoch, length, "val", values)

    def _row(self, step, epoch, length, split, values) -> None:
        row = {"step": step, "epoch": epoch, "length": "" if length is None else length, "split": split}
        for c in self.columns[4:]:
            v = values.get(c, "")
            row[c] = f"{v:.6g}" if isinstance(v, float) else v
        self.rows.append(row)
        self.flush()

    def flush(self) -> None:
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=self.columns, extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        for r in self.rows:
            writer.writerow(r)
        write_text(self.path, buf.getvalue())


def read_losses(path: str | Path) -> list[dict]:
    """Rows of a ``losses.csv`` with numbers parsed (empty cells become None)."""
    path = Path(path)
    if path.is_dir():
        hint = (f"pass {path / 'losses.csv'}" if (path / "losses.csv").is_file() else
                f"pass RUN/<stage>/losses.csv, e.g. {path / 'vae' / 'losses.csv'}")
        raise T2MLabError(f"{path} is a folder, not a loss log; {hint}")
    if not path.is_file():
        raise T2MLabError(f"no loss log at {path}; train the stage first")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise T2MLabError(f"{path} is not a text loss log (not UTF-8); pass a losses.csv written by training") from None
    out = []
    for line, row in enumerate(csv.DictReader(io.StringIO(text)), start=2):
        parsed = {}
        for k, v in row.items():
            if v in ("", None):
                parsed[k] = None
            elif k == "split":
                parsed[k] = v
            else:
                try:
                    f = float(v)
                except (TypeError, ValueError):
                    raise T2MLabError(f"{path} line {line}: column {k!r} holds {v!r}, not a number; the log is damaged "
                                      "(rerunning the stage's training rewrites it)") from None
                parsed[k] = int(f) if k in ("step", "epoch", "length") else f
        out.append(parsed)
    return out


# ---------------------------------------------------------------------------- checkpoints
def stage_checkpoint(run_dir: Path, stage: str) -> Path:
    return Path(run_dir) / stage / "checkpoint.pt"


def save_stage(run_dir: Path, stage: str, stage_hash: str, models: dict, optimizers: dict, progress: dict,
               log: LossLog | None) -> None:
    """Write ``RUN/<stage>/checkpoint.pt`` atomically: everything a resume needs."""
    state = {
        "format": CHECKPOINT_FORMAT,
        "stage": stage,
        "hash": stage_hash,
        "models": {k: m.state_dict() for k, m in models.items()},
        "optimizers": {k: o.state_dict() for k, o in optimizers.items()},
        "progress": dict(progress),
        "log": log.state() if log is not None else {},
        "rng": rng_state(),
    }
    save_checkpoint(stage_checkpoint(run_dir, stage), state, None)


def load_stage(run_dir: Path, stage: str) -> dict | None:
    """The stage checkpoint's state, or None when there is none yet."""
    path = stage_checkpoint(run_dir, stage)
    if not path.is_file():
        return None
    fix = retrain_hint(run_dir, stage)
    state = load_checkpoint(path, fix=fix)
    if state.get("format") != CHECKPOINT_FORMAT or state.get("stage") != stage:
        raise T2MLabError(f"{path} is not a t2mlab {stage} checkpoint; {fix}")
    return state


def load_finished_stage(run_dir: Path, stage: str, what: str) -> dict:
    """The checkpoint state of a FINISHED stage (its ``DONE`` marker is there), for inference.

    A stage still training (or stopped) has a checkpoint of its latest step but no ``DONE``:
    generating from it, or evaluating it, would silently use half-trained weights, so it is a
    ``T2MLabError`` naming the command that finishes it.
    """
    if (Path(run_dir) / stage / "DONE").is_file() and not stage_checkpoint(run_dir, stage).is_file():
        raise T2MLabError(f"run folder {run_dir} marks its {what} finished ({stage}/DONE) but "
                          f"{stage_checkpoint(run_dir, stage)} is missing (deleted or lost); put the checkpoint back, "
                          f"or {retrain_hint(run_dir, stage)}")
    if done_hash(run_dir, stage, remove_stale=False) is None:
        started = stage_checkpoint(run_dir, stage).is_file()
        raise T2MLabError(f"run folder {run_dir} has no finished {what} ({stage}/DONE"
                          f"{'; its training stopped before the end' if started else ''}); run "
                          f"{train_command(run_dir, stage)} to finish it")
    return load_stage(Path(run_dir), stage)


def load_stage_weights(module: torch.nn.Module, state: dict, key: str, run_dir: Path, stage: str) -> None:
    """``module`` gets the stage checkpoint's ``models[key]``; weights that do not fit the module the
    run's ``config.json`` builds (the config edited, or the stage folder copied from another run)
    are one clear error with the fix, not a ``load_state_dict`` traceback."""
    from t2mlab.checkpoint import load_state_strict

    fix = (f"the run's config.json does not describe the model these {stage} weights were trained as (it was edited, "
           f"or {Path(run_dir) / stage} comes from another run); restore the config.json they were trained with, or "
           f"{retrain_hint(run_dir, stage)}")
    models = state.get("models") if isinstance(state, dict) else None
    load_state_strict(module, (models or {}).get(key), f"models/{key}", stage_checkpoint(run_dir, stage), fix)


def retrain_hint(run_dir: Path, stage: str) -> str:
    """The fix for a damaged stage: delete its folder and train it again (same flags as before)."""
    work = Path(run_dir).parent  # the evaluator trains its own autoencoder in <work>/autoencoder
    if work.name.startswith(".evaluator-") and work.name.endswith(".partial"):
        return f"delete {work} (an unfinished evaluator's work folder) and rerun to retrain that evaluator"
    return f"retrain the stage: delete {Path(run_dir) / stage} and rerun {train_command(run_dir, stage)}"


def restore(state: dict, models: dict, optimizers: dict) -> None:
    for k, m in models.items():
        m.load_state_dict(state["models"][k])
    for k, o in optimizers.items():
        o.load_state_dict(state["optimizers"][k])


def mark_done(run_dir: Path, stage: str, stage_hash: str, summary: dict) -> None:
    """Write ``RUN/<stage>/DONE``: the stage hash, a summary, and how the stage was trained
    (``trained``: code revision, torch threads, machine, time). ``provenance.json`` is rewritten
    whenever a run folder is reopened (its ``created`` keeps the first opening's revision);
    ``trained`` stays with the stage's weights."""
    from t2mlab.io import write_json
    from t2mlab.provenance import code_revision, machine_info

    trained = {"code_revision": code_revision(), "torch_threads": torch.get_num_threads(),
               "machine": machine_info(), "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    write_json(Path(run_dir) / stage / "DONE", {"hash": stage_hash, **summary, "trained": trained})


def done_hash(run_dir: Path, stage: str, *, remove_stale: bool = True) -> str | None:
    """The stage hash in ``RUN/<stage>/DONE``, or None when the stage is not done.

    A DONE marker beside a damaged checkpoint (not a complete zip archive: garbage or cut short)
    is a ``T2MLabError`` with the retrain fix. A DONE marker without its ``checkpoint.pt``
    (deleted or lost) does not count. Training (``remove_stale=True``) removes it, with one
    warning, and trains the stage again instead of "reusing" it with no weights to load;
    removing it means a retrain interrupted after its first checkpoint resumes rather than
    passing for finished. Reading a run for generation or evaluation (``remove_stale=False``)
    changes nothing in the folder.
    """
    from t2mlab.io import read_json

    path = Path(run_dir) / stage / "DONE"
    if not path.is_file():
        return None
    info = read_json(path, "stage marker")
    if not isinstance(info, dict):
        raise T2MLabError(f"stage marker {path} is not a JSON object; {retrain_hint(run_dir, stage)}")
    ckpt = stage_checkpoint(run_dir, stage)
    if ckpt.is_file() and not zipfile.is_zipfile(ckpt):  # torch.save writes a zip archive; this reads only its end
        raise T2MLabError(f"{ckpt} is damaged (not a complete torch archive), so the finished {stage} stage cannot be "
                          f"reused; {retrain_hint(run_dir, stage)}")
    if not ckpt.is_file():
        if not remove_stale:
            return None
        path.unlink()
        warn(f"{path} was there but {ckpt} is missing, so the stale marker was "
             f"removed and the {stage} stage counts as not trained (it trains again)")
        return None
    return info.get("hash")


# ------------------------------------------------------------------------------ progress
def progress_bar(total: int | None, desc: str, enabled, initial: int = 0):
    """A tqdm bar (``enabled`` True), plain log lines (``enabled="log"``: `train --no-progress`,
    for nohup or a batch queue) or nothing (False)."""
    if enabled == "log":
        return LogLines(total, desc, initial=initial)
    if enabled:
        from tqdm.auto import tqdm

        return tqdm(total=total, desc=desc, initial=initial, dynamic_ncols=True, leave=False)
    return _NoBar()


class _NoBar:
    def update(self, n=1):
        pass

    def set_postfix(self, *a, **k):
        pass

    def set_description(self, *a, **k):
        pass

    def close(self):
        pass


class LogLines(_NoBar):
    """The progress bar's interface, written as one line on stderr at most every ``every`` seconds,
    whenever the description changes (the VAE's curriculum length) and when the stage ends:
    ``vae L=12: step 340/1000, loss=0.1234, epoch=3 (5.2 steps/s)``."""

    def __init__(self, total: int | None, desc: str, initial: int = 0, every: float = 30.0, file=None):
        self.total, self.desc, self.n, self.every = total, desc, int(initial), float(every)
        self.file = file
        self.postfix: dict = {}
        self._t0 = self._last = time.perf_counter()
        self._n0 = self.n
        self._written = None

    def update(self, n=1):
        self.n += n
        if time.perf_counter() - self._last >= self.every:
            self.write()

    def set_postfix(self, *a, **k):
        self.postfix = dict(k)

    def set_description(self, desc, *a, **k):
        if desc != self.desc:
            if self.n != self._n0:
                self.write()  # the end of the previous description's steps
            self.desc = desc

    def write(self):
        import sys

        now = time.perf_counter()
        done = f"{self.n}/{self.total}" if self.total else str(self.n)
        extra = "".join(f", {k}={v}" for k, v in self.postfix.items())
        rate = (self.n - self._n0) / (now - self._t0) if now > self._t0 and self.n > self._n0 else None
        line = f"{self.desc}: step {done}{extra}" + (f" ({rate:.2f} steps/s)" if rate else "")
        if line != self._written:
            print(line, file=self.file or sys.stderr, flush=True)
            self._written = line
        self._last = now

    def close(self):
        self.write()


class StepTimer:
    """Mean wall time and process CPU time per training step (checkpoints and validation excluded).

    On a shared machine the CPU time is the better estimate of the wall time on an idle one.
    """

    def __init__(self, state: dict | None = None):
        """``state`` (from ``state()``, kept in a checkpoint) continues a resumed stage's means."""
        state = state or {}
        self.total = float(state.get("total", 0.0))
        self.cpu = float(state.get("cpu", 0.0))
        self.steps = int(state.get("steps", 0))
        self._t = self._c = None

    def state(self) -> dict:
        return {"total": self.total, "cpu": self.cpu, "steps": self.steps}

    def start(self):
        self._t, self._c = time.perf_counter(), time.process_time()

    def stop(self):
        self.total += time.perf_counter() - self._t
        self.cpu += time.process_time() - self._c
        self.steps += 1

    @property
    def mean(self) -> float:
        return self.total / self.steps if self.steps else math.nan

    @property
    def cpu_mean(self) -> float:
        return self.cpu / self.steps if self.steps else math.nan


#: ``hook(stage, step, losses)`` runs after every training step (tests use it to stop a stage as a
#: kill would). The networks' train/eval modes are set once per epoch (VAE: once per training pass),
#: outside the timed steps, so a hook that switches a network to eval mode must switch it back.
Hook = Callable[[str, int, dict], None]


# ----------------------------------------------------------------- the epoch-stage driver
def train_batches(loader, train_step: Callable, prog: dict, *, stage: str, run_dir: Path, log: LossLog, bar,
                  timer: StepTimer, save: Callable, checkpoint_every: int, hook: Hook | None, spent: Callable,
                  length=None, counters: tuple[str, ...] = ("step", "batch")) -> None:
    """The inner loop of every stage: ``train_step(batch, step)`` per batch of ``loader``, until
    the loader ends or ``spent()`` (a step budget) says so.

    After each step: the losses kept in ``prog["last"]`` (they ride in the checkpoint), a non-finite
    loss stops the stage (``check_finite_loss``), ``counters`` of ``prog`` grow by one, the loss log
    and the progress bar are updated, a checkpoint is written every ``checkpoint_every`` steps, and
    ``hook(stage, step, losses)`` runs (the tests' kill points).
    """
    for batch in loader:
        timer.start()
        last = train_step(batch, prog["step"])
        timer.stop()
        prog["last"] = {k: float(x) for k, x in last.items()}
        check_finite_loss(stage, prog["step"] + 1, last, run_dir)
        for counter in counters:
            prog[counter] += 1
        log.add_train(prog["step"], prog["epoch"], length, last)
        bar.update(1)
        bar.set_postfix(loss=f"{last.get('loss', float('nan')):.4f}", epoch=prog["epoch"])
        if checkpoint_every and prog["step"] % checkpoint_every == 0:
            save()
        if hook is not None:
            hook(stage, prog["step"], last)
        if spent():
            break


def stage_summary(prog: dict, timer: StepTimer) -> dict:
    """The part of a stage's summary (its DONE marker) that every stage has."""
    return {"steps": prog["step"], "epochs": prog["epoch"], "seconds": round(prog["seconds"], 3),
            "threads_during_training": prog["torch_threads"],
            "sec_per_step": timer.mean if timer.steps else None,
            "cpu_sec_per_step": timer.cpu_mean if timer.steps else None,
            "final": {k: round(float(x), 6) for k, x in prog["last"].items()} if prog["last"] else None}


def run_epoch_stage(*, stage: str, run_dir: Path, stage_hash: str, models: dict, optimizers: dict,
                    make_loader: Callable, train_step: Callable, validate: Callable | None, epochs: int,
                    max_steps: int, log: LossLog, progress: bool | str, checkpoint_every: int,
                    hook: Hook | None = None, length=None) -> dict:
    """Epochs of ``train_step`` over ``make_loader(epoch, start_batch)``, resumable, with budgets.

    The stage ends after ``epochs`` epochs or ``max_steps`` steps (0 = unbounded), whichever
    comes first; ``validate(epoch)`` runs after every epoch (and after a budget stop); a
    checkpoint is written every ``checkpoint_every`` steps and after every epoch. Used by the
    autoencoder and length-estimator stages (the VAE adds its curriculum around the same parts).
    Returns the summary that is also written to ``RUN/<stage>/DONE``.
    """
    run_dir = Path(run_dir)
    # "last" (the last step's losses) and "timer" ride in the checkpoint, so a stage resumed after
    # its last step (killed before DONE) reports them as the uninterrupted run does
    prog = {"step": 0, "epoch": 0, "batch": 0, "seconds": 0.0, "last_val": None, "last": {}, "timer": None}
    resume_stage(run_dir, stage, models, optimizers, log, prog)
    timer = StepTimer(prog["timer"])
    total = None
    if max_steps > 0:
        total = max_steps
    bar = progress_bar(total, stage, progress, initial=prog["step"])
    t_stage = time.perf_counter()
    seconds0 = prog["seconds"]

    def save():
        prog["seconds"] = seconds0 + time.perf_counter() - t_stage
        prog["timer"] = timer.state()
        save_stage(run_dir, stage, stage_hash, models, optimizers, prog, log)

    try:
        # prog["batch"] > 0 with the budget spent: resumed from a checkpoint taken on the budget's
        # last step, before that epoch's validation, which still has to run (and train nothing)
        while prog["epoch"] < epochs and (budget_left(prog["step"], max_steps) or prog["batch"] > 0):
            loader = make_loader(prog["epoch"], prog["batch"]) if budget_left(prog["step"], max_steps) else ()
            for m in models.values():  # validate() leaves them in eval mode; nothing else changes it
                m.train()
            train_batches(loader, train_step, prog, stage=stage, run_dir=run_dir, log=log, bar=bar, timer=timer, save=save,
                          checkpoint_every=checkpoint_every, hook=hook, length=length,
                          spent=lambda: not budget_left(prog["step"], max_steps))
            if validate is not None:
                val = validate(prog["epoch"])
                if val:
                    log.add_val(prog["step"], prog["epoch"], length, val)
                    prog["last_val"] = {k: float(v) for k, v in val.items()}
            prog["epoch"] += 1
            prog["batch"] = 0
            save()
    finally:
        bar.close()
    save()
    summary = {**stage_summary(prog, timer), "val": prog["last_val"]}
    mark_done(run_dir, stage, stage_hash, summary)
    return summary


def reused_summary(run_dir: Path, stage: str) -> dict:
    from t2mlab.io import read_json

    info = read_json(Path(run_dir) / stage / "DONE", "stage marker")
    info.pop("hash", None)
    return {**info, "reused": True}


def stage_text_datasets(cfg, ctx, stage: str) -> dict:
    """Train (and, if the split exists, val) ``TextMotionDataset``s of one stage, seeded by (train.seed, stage).

    The length estimator and the temporal VAE both train on these; the VAE's curriculum then
    calls ``reset_max_len`` on them.
    """
    from t2mlab.train.dataset import text_datasets

    items, val_error = {"train": ctx.split_items("train")}, None
    try:
        items["val"] = ctx.split_items("val")
    except T2MLabError as err:  # no val split, or nothing in it passes the length filter
        val_error = str(err)
    ds = text_datasets(ctx.folder, items, ctx.vectors, ctx.mean, ctx.std, cfg, kind="train",
                       seed=mix_seed(cfg.train.seed, stage))
    if val_error is not None:
        ds["val_error"] = val_error  # for ValidationCheck's warning
    return ds


class ValidationCheck:
    """Whether a stage's val set can be validated on (at least one batch), with ONE warning per
    stage when it cannot: training goes on, but the user learns that no val losses are logged
    and what that changes (the VAE's curriculum decides its lengths on them)."""

    def __init__(self, stage: str, batch_size: int):
        self.stage, self.batch_size, self.warned = stage, int(batch_size), False

    def usable(self, ds, consequence: str, reason: str | None = None, where: str = "") -> bool:
        if ds is not None and len(ds) >= self.batch_size:
            return True
        if not self.warned:
            self.warned = True
            have = (f"no val set ({reason})" if reason else "no val set") if ds is None else \
                f"the val set has {len(ds)} items{where}, fewer than one batch of {self.batch_size}"
            warn(f"the {self.stage} stage cannot validate: {have}; {consequence}")
        return False


def threads_so_far(history, what: str, step: int) -> list[int]:
    """The torch thread counts a resumed training has run with, this process's added.

    The thread count changes how sums are split, so the rounding: a stage resumed with another
    count ends with other numbers than an uninterrupted run with either. That is legal (a killed
    run may resume anywhere) but is said once, with the fix, and recorded.
    """
    history = list(dict.fromkeys(int(t) for t in (history or [])))  # in the order they were first used
    now = torch.get_num_threads()
    if history and now not in history:
        first = history[0]
        warn(f"{what} resumes at step {step} with {now} torch threads, but it ran with "
             f"{', '.join(map(str, history))} so far, so its numbers will differ in rounding from an "
             f"uninterrupted run; for those, resume with {first} thread{'s' if first > 1 else ''} "
             f"(--threads {first} where the command has it, else OMP_NUM_THREADS={first})")
    return history + ([now] if now not in history else [])


def resume_stage(run_dir, stage: str, models: dict, optimizers: dict, log: "LossLog", prog: dict) -> bool:
    """Continue a stage from its last checkpoint, if any: weights, optimisers, progress, loss log, RNGs.

    ``prog`` (the fresh-start counters) is updated in place; the loss log is cut back to the
    checkpoint's step so rows written after it are not duplicated. ``prog["torch_threads"]``
    lists the thread counts the stage has run with (``threads_so_far``). Returns whether it resumed.
    """
    state = load_stage(Path(run_dir), stage)
    if state is None:
        log.reset()
        prog["torch_threads"] = threads_so_far(None, f"the {stage} stage", 0)
        return False
    restore(state, models, optimizers)
    prog.update(state["progress"])
    prog["torch_threads"] = threads_so_far(prog.get("torch_threads"), f"the {stage} stage of {run_dir}", prog["step"])
    log.load_state(state["log"])
    log.truncate(prog["step"])
    set_rng_state(state["rng"])
    return True


__all__ = [
    "CHECKPOINT_FORMAT", "STAGES", "StageStopped", "mix_seed", "step_generator", "seed_everything",
    "rng_state", "set_rng_state", "check_finite_loss", "budget_left", "clip_per_network", "optimisation_step",
    "LossLog", "read_losses", "stage_checkpoint", "save_stage", "load_stage", "load_finished_stage",
    "load_stage_weights", "retrain_hint", "restore", "mark_done", "done_hash", "progress_bar", "LogLines", "StepTimer",
    "Hook", "train_batches", "stage_summary", "run_epoch_stage", "reused_summary", "stage_text_datasets",
    "ValidationCheck", "threads_so_far", "resume_stage",
]
