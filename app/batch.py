"""``snippet batch``: many snippets of one activity, one per seed, on the local cores or a Ray cluster.

Every seed is one :func:`app.make.make_snippet` call, seeded on its own, so the work is embarrassingly parallel
and each snippet is byte for byte what ``snippet run --seed S --formats F`` writes (``report.json`` but its
``timings``), whatever the number of workers or machines. The batch's folder holds::

    DIR/batch.json           what the batch makes (activity, venue or spec, model, formats, iterations): a
                             resumed batch must make the same
    DIR/manifest.jsonl       one line per attempt, in the order they ended: seed, status, the files with their
                             SHA-256, the solver's constraints met, the independent check's verdict, timings
    DIR/seed-000000/ ...     one complete snippet folder per seed

Workers (:class:`PoolRunner`, the default: a local process pool, nothing to start; :class:`RayRunner`:
``--ray auto`` starts a local Ray, ``--ray ADDRESS`` joins a cluster) make the files in memory and send them
back; only this process writes, each snippet into a temporary folder renamed into place when complete
(:func:`snippet.guard.write_folder`), then its manifest line. So an interrupted batch leaves only complete
snippet folders, and running it again skips them (a folder whose line the interrupt cut off gets its line then).

A seed that fails (bad luck of the generator, a bug, its worker killed or out of memory) is recorded with its
message and tried once more; it never stops the batch. Workers run one thread each (OpenMP, MKL, OpenBLAS,
torch) at the niceness asked for (default: this process's), and are replaced after
:data:`MAX_TASKS_PER_WORKER` snippets so that memory stays bounded.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import sys
import time
from collections import Counter, deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from snippet import guard
from snippet.errors import UserError
from snippet.progress import ProgressBar
from snippet.text import format_table

BATCH_FORMAT = "activity-snippets/batch"
BATCH_VERSION = 1
BATCH_FILE = "batch.json"
MANIFEST_FILE = "manifest.jsonl"
ATTEMPTS = 2  # a failed seed is tried once more
MAX_TASKS_PER_WORKER = 25  # snippets a worker makes before it is replaced: memory stays bounded
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS")
FOLDER = re.compile(r"seed-(\d+)")
LOST = "its worker process died (killed, or out of memory)"


def folder_name(seed: int) -> str:
    """The folder of one seed's snippet.

    >>> folder_name(7), folder_name(1234567)
    ('seed-000007', 'seed-1234567')
    """
    return f"seed-{seed:06d}"


@dataclass(frozen=True)
class Job:
    """What every snippet of a batch is made with: :func:`app.make.make_snippet`'s arguments but the seed.
    Files are absolute paths, so that a worker in another folder (or on another machine with the same
    layout) reads the same ones."""

    activity: str
    venue: str | None = None
    spec: str | None = None
    model: str | None = None
    scene: str | None = None
    formats: tuple[str, ...] = ("keyframes", "snippet")
    iterations: int | None = None
    max_keyframes: int = 20

    def settings(self) -> dict:
        """``batch.json``'s part that a resumed batch must match."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


# -- in a worker ----------------------------------------------------------------------------------------------


def make_one(job: Job, seed: int) -> dict:
    """One seed's snippet in the worker: ``{"seed", "ok": True, "files", "cpu", "wall", "worker"}``, or, where it
    failed, ``"ok": False`` with the ``message`` (a user error's own, a bug's type and first line)."""
    from app.make import make_snippet

    wall, cpu = time.perf_counter(), time.process_time()
    try:
        result = make_snippet(job.activity, seed, venue=job.venue, spec=job.spec, model=job.model, scene=job.scene,
                              formats=job.formats, iterations=job.iterations, max_keyframes=job.max_keyframes)
        outcome = {"ok": True, "files": result.files}
    except UserError as error:
        outcome = {"ok": False, "message": str(error)}
    except Exception as error:  # noqa: BLE001 - a bug in one seed is that seed's failure, not the batch's
        first = str(error).splitlines()[0][:300] if str(error) else ""
        outcome = {"ok": False, "message": f"{type(error).__name__}: {first}" if first else type(error).__name__}
    return {"seed": seed, **outcome, "cpu": time.process_time() - cpu, "wall": time.perf_counter() - wall,
            "worker": os.getpid()}


def _start_worker(niceness: int | None) -> None:
    """A pool worker's start: its niceness and one thread (the thread variables are in its environment from
    :func:`_worker_environment`, before numpy was imported; sampling imports no torch)."""
    if niceness is not None:
        current = os.nice(0)
        if niceness > current:
            os.nice(niceness - current)
    torch = sys.modules.get("torch")  # sampling is numpy's (generator.inference): torch only where already loaded
    if torch is not None:
        torch.set_num_threads(1)
    _one_process()


def _one_process() -> None:
    """A worker solves in its own process only (no second one beside a solve's annealing, solver.beside.BESIDE):
    the pool already has a worker on every core."""
    import solver.beside

    solver.beside.BESIDE = False


def _ray_make_one(job: Job, seed: int) -> dict:
    import ray

    torch = sys.modules.get("torch")  # as _start_worker
    if torch is not None:
        torch.set_num_threads(1)
    _one_process()
    # which of the cluster's nodes made it (the manifest's ``node``): on a cluster, where a seed ran
    return make_one(job, seed) | {"node": ray.get_runtime_context().get_node_id()}


# -- runners: submit a seed, wait for outcomes ------------------------------------------------------------------


@contextlib.contextmanager
def _worker_environment(extra: dict[str, str] | None = None) -> Iterator[None]:
    """One thread per worker: the variables numpy's and torch's thread pools read when imported, set while the
    workers start (they inherit this process's environment); restored after."""
    values = {name: "1" for name in THREAD_VARIABLES} | (extra or {})
    saved = {name: os.environ.get(name) for name in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


class PoolRunner:
    """A local process pool of ``workers`` processes (spawned: torch is not fork-safe), each replaced after
    :data:`MAX_TASKS_PER_WORKER` tasks. A worker that dies breaks the pool: the seeds it and the others were
    making come back as lost (:data:`LOST`) and a new pool takes the next ones."""

    def __init__(self, workers: int | None, niceness: int | None = None, max_tasks: int = MAX_TASKS_PER_WORKER):
        workers = workers or os.cpu_count() or 1
        self.workers, self.niceness, self.max_tasks = workers, niceness, max_tasks
        self.executor = None
        self.futures: dict = {}  # future -> its seed
        self.pools: dict = {}  # future -> the pool it was given to

    def _executor(self):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        if self.executor is None:
            self.executor = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                                initializer=_start_worker, initargs=(self.niceness,),
                                                max_tasks_per_child=self.max_tasks)
        return self.executor

    def submit(self, job: Job, seed: int) -> None:
        from concurrent.futures.process import BrokenProcessPool

        with _worker_environment():
            try:
                future = self._executor().submit(make_one, job, seed)
            except BrokenProcessPool:  # a worker died since the last wait: its seeds come back lost from the
                self._retire()         # next waits, and a new pool takes this one
                future = self._executor().submit(make_one, job, seed)
        self.futures[future] = seed
        self.pools[future] = self.executor

    def wait(self) -> list[dict]:
        from concurrent.futures import FIRST_COMPLETED
        from concurrent.futures import wait as wait_for
        from concurrent.futures.process import BrokenProcessPool

        done, _ = wait_for(list(self.futures), return_when=FIRST_COMPLETED)
        outcomes = []
        for future in done:
            seed, pool = self.futures.pop(future), self.pools.pop(future)
            try:
                outcomes.append(future.result())
            except BrokenProcessPool:
                outcomes.append({"seed": seed, "ok": False, "message": LOST})
                if pool is self.executor:  # not a new pool that already replaced the broken one
                    self._retire()
        return outcomes

    def _retire(self) -> None:
        if self.executor is not None:  # its other futures fail too and are collected by later waits
            self.executor.shutdown(wait=False, cancel_futures=True)
            self.executor = None

    def close(self, abort: bool = False) -> None:
        """Stop the pool: after the tasks under way, or, with ``abort`` (an interrupt), at once."""
        if self.executor is not None:
            if abort:  # the workers are ours to end: nothing they were making is kept
                for process in list(getattr(self.executor, "_processes", {}).values()):
                    process.terminate()
            self.executor.shutdown(wait=not abort, cancel_futures=True)
            self.executor = None

    @property
    def busy(self) -> int:
        return len(self.futures)


class RayRunner:
    """Tasks on Ray: ``address`` ``"auto"`` starts a local cluster of ``workers`` CPUs (workers at niceness 0 or
    the one asked for, not Ray's default 15, which on a loaded machine finishes nothing), another address joins
    that cluster (its nodes set their own niceness: start them with ``RAY_worker_niceness=0``). Every task
    takes one CPU and one thread; a worker is replaced after :data:`MAX_TASKS_PER_WORKER` tasks; Ray itself
    runs a task again once if its worker dies."""

    def __init__(self, workers: int | None, address: str = "auto", niceness: int | None = None,
                 max_tasks: int = MAX_TASKS_PER_WORKER):
        try:
            import ray
        except ImportError:
            raise UserError("Ray is not installed: pip install 'activity-snippets[ray]' (make install does)") from None
        self.ray = ray
        root = str(Path(__file__).resolve().parent.parent)  # the workers import this copy of the project
        path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)
        env = {name: "1" for name in THREAD_VARIABLES} | {"PYTHONPATH": path}
        with _worker_environment({"RAY_worker_niceness": str(niceness or 0)}):
            if address == "auto":
                # "local": a new cluster of its own, never one another program left running on this machine
                ray.init(address="local", num_cpus=workers or os.cpu_count() or 1, include_dashboard=False,
                         log_to_driver=False, runtime_env={"env_vars": env}, configure_logging=False)
            else:
                try:
                    ray.init(address=address, log_to_driver=False, runtime_env={"env_vars": env},
                             configure_logging=False)
                except (ConnectionError, ValueError, RuntimeError) as error:
                    raise UserError(f"cannot join the Ray cluster at {address}: {error}") from None
        # as many tasks in flight as the cluster has CPUs (or as asked for)
        self.workers = workers or max(int(ray.cluster_resources().get("CPU", 1)), 1)
        self.remote = ray.remote(num_cpus=1, max_retries=1, max_calls=max_tasks)(_ray_make_one)
        self.refs: dict = {}

    def submit(self, job: Job, seed: int) -> None:
        self.refs[self.remote.remote(job, seed)] = seed

    def wait(self) -> list[dict]:
        ready, _ = self.ray.wait(list(self.refs), num_returns=1)
        outcomes = []
        for ref in ready:
            seed = self.refs.pop(ref)
            try:
                outcomes.append(self.ray.get(ref))
            except self.ray.exceptions.RayError as error:  # its worker died twice, or Ray lost it
                outcomes.append({"seed": seed, "ok": False, "message": f"{LOST}: {type(error).__name__}"})
        return outcomes

    def close(self, abort: bool = False) -> None:
        for ref in self.refs:
            self.ray.cancel(ref, force=True)
        self.refs.clear()
        self.ray.shutdown()

    @property
    def busy(self) -> int:
        return len(self.refs)


# -- the batch folder -----------------------------------------------------------------------------------------


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def manifest_entry(seed: int, files: dict[str, bytes], *, attempt: int | None = None, cpu: float | None = None,
                   wall: float | None = None, overhead: float | None = None, worker: int | None = None,
                   node: str | None = None) -> dict:
    """A made seed's manifest line: its files and their SHA-256, the solver's constraints met, the check's
    verdict (from its ``report.json``) and timings (the report's per phase; ``cpu`` and ``wall`` of the whole
    call in its worker; ``overhead``: the time from submitting it to its files here, less ``wall``); ``worker``,
    the process id that made it, and on Ray ``node``, the id of the cluster node it ran on."""
    report = json.loads(files["report.json"])
    verdict = report["plausibility"]
    timings = dict(report["timings"])
    if cpu is not None:
        timings |= {"cpu": round(cpu, 3), "wall": round(wall, 3), "overhead": round(overhead or 0.0, 3)}
    return {"seed": seed, "status": "ok", **({"attempt": attempt} if attempt else {}), "folder": folder_name(seed),
            "files": {name: sha256(files[name]) for name in sorted(files)},
            "constraints": report["constraints"],
            "check": {"passed": verdict["passed"], "failures": len(verdict["failures"]),
                      "counts": verdict["counts"]},
            "timings": timings, **({"worker": worker} if worker is not None else {}),
            **({"node": node} if node is not None else {})}


def _read_folder(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file() and p.name != guard.MANIFEST}


class BatchFolder:
    """``DIR``: its settings, its manifest (appended line by line, by this process only) and its complete seeds."""

    def __init__(self, out: Path, job: Job):
        self.out = out
        self.job = job
        self.manifest = out / MANIFEST_FILE

    def open(self) -> None:
        """Make ``DIR``, or take up the batch in it: the same settings, stale temporary folders removed, a
        manifest line cut off by an interrupt dropped."""
        settings = {"format": BATCH_FORMAT, "version": BATCH_VERSION, **self.job.settings()}
        recorded = self.out / BATCH_FILE
        if self.out.exists() and not self.out.is_dir():
            raise UserError(f"{self.out}: is not a folder")
        if recorded.is_file():
            try:
                before = json.loads(recorded.read_text(encoding="utf-8"))
            except ValueError:
                raise UserError(f"{recorded}: not a batch file this project wrote") from None
            if before != settings:
                changed = [k for k in settings if before.get(k) != settings[k]]
                raise UserError(f"{self.out}: a batch made with other settings ({', '.join(changed)}: "
                                f"{', '.join(repr(before.get(k)) for k in changed)}); give the same ones to take it "
                                "up, or a new output folder")
        elif self.out.is_dir() and any(self.out.iterdir()):
            raise UserError(f"{self.out}: a folder that is not a batch's (no {BATCH_FILE}); give a new or empty one")
        else:
            try:
                self.out.mkdir(parents=True, exist_ok=True)
            except OSError as error:
                raise UserError(f"{self.out}: cannot create it: {error.strerror or error}") from None
            guard.write_file(recorded, (json.dumps(settings, indent=2) + "\n").encode("utf-8"), UserError)
        for entry in self.out.iterdir():  # staging folders of snippets an interrupt cut off
            if entry.is_dir() and entry.name.startswith(".seed-"):
                import shutil

                shutil.rmtree(entry, ignore_errors=True)
        if self.manifest.is_file():
            text = self.manifest.read_bytes()
            if text and not text.endswith(b"\n"):
                self.manifest.write_bytes(text[:text.rfind(b"\n") + 1])

    def lines(self) -> list[dict]:
        if not self.manifest.is_file():
            return []
        return [json.loads(line) for line in self.manifest.read_text(encoding="utf-8").splitlines() if line.strip()]

    def complete(self) -> set[int]:
        """The seeds whose folder is in place (a folder's name appears only once it is complete)."""
        seeds = set()
        for entry in self.out.iterdir():
            match = FOLDER.fullmatch(entry.name)
            if match and (entry / guard.MANIFEST).is_file():
                seeds.add(int(match.group(1)))
        return seeds

    def append(self, line: dict) -> None:
        with open(self.manifest, "a", encoding="utf-8") as f:
            f.write(json.dumps(line, sort_keys=False) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def write(self, seed: int, files: dict[str, bytes]) -> None:
        guard.write_folder(files, self.out / folder_name(seed))


# -- the batch ------------------------------------------------------------------------------------------------


@dataclass
class Summary:
    """What a batch did: seeds made now, found complete, failed (seed -> last message); times."""

    seeds: int
    made: list[int]
    skipped: list[int]
    failed: dict[int, str]
    retried: list[int]
    seconds: float
    cpu: float  # the workers' CPU seconds over the snippets made now
    entries: list[dict]  # the manifest lines of the seeds made now

    @property
    def per_hour(self) -> float:
        return len(self.made) / self.seconds * 3600 if self.seconds > 0 else 0.0


def _eta(seconds: float) -> str:
    """
    >>> _eta(42), _eta(3725)
    ('42s', '1h02m')
    """
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"


def run_batch(job: Job, seeds: Sequence[int], out: str | Path, *, workers: int | None = None, ray: str | None = None,
              niceness: int | None = None, progress: bool = True, stream=None,
              on_written: Callable[[int], None] | None = None) -> Summary:
    """Make one snippet per seed of ``seeds`` into ``out`` (module docstring), skipping the seeds already complete.

    ``workers``: processes, or Ray CPUs (default: this machine's cores; a joined cluster's CPUs); ``ray``:
    ``None`` for the local pool, ``"auto"`` or a cluster's address; ``niceness``: the workers' (default: this
    process's); ``on_written(seed)`` is called after each snippet's folder and manifest line are in place.
    """
    out = Path(out)
    seeds = list(dict.fromkeys(seeds))  # each once
    stream = stream or sys.stderr
    folder = BatchFolder(out, job)
    folder.open()
    done = folder.complete()
    recorded = {line["seed"] for line in folder.lines() if line.get("status") == "ok"}
    for seed in sorted(done - recorded):  # its folder was renamed in, its line not yet written
        folder.append(manifest_entry(seed, _read_folder(out / folder_name(seed))))
    skipped = [s for s in seeds if s in done]
    todo = deque(s for s in seeds if s not in done)
    niceness = os.nice(0) if niceness is None else niceness
    started = time.perf_counter()
    bar = ProgressBar(len(todo), "batch", stream) if progress and todo else None
    attempts: Counter[int] = Counter()
    made: list[int] = []
    failed: dict[int, str] = {}
    retried: list[int] = []
    entries: list[dict] = []
    cpu = 0.0
    submitted: dict[int, float] = {}
    runner = (RayRunner(workers, ray, niceness) if ray else PoolRunner(workers, niceness)) if todo else None
    ended = False
    try:
        while todo or (runner is not None and runner.busy):
            while todo and runner.busy < runner.workers:
                seed = todo.popleft()
                attempts[seed] += 1
                submitted[seed] = time.perf_counter()
                runner.submit(job, seed)
            for outcome in runner.wait():
                seed = outcome["seed"]
                if "wall" in outcome:  # what the runner's round trip cost beyond the work in the worker
                    outcome["overhead"] = max(time.perf_counter() - submitted[seed] - outcome["wall"], 0.0)
                if outcome["ok"]:
                    folder.write(seed, outcome["files"])
                    entry = manifest_entry(seed, outcome["files"], attempt=attempts[seed], cpu=outcome["cpu"],
                                           wall=outcome["wall"], overhead=outcome["overhead"],
                                           worker=outcome["worker"], node=outcome.get("node"))
                    folder.append(entry)
                    entries.append(entry)
                    made.append(seed)
                    cpu += outcome["cpu"]
                    failed.pop(seed, None)
                    if on_written is not None:
                        on_written(seed)
                else:
                    again = attempts[seed] < ATTEMPTS
                    folder.append({"seed": seed, "status": "failed", "attempt": attempts[seed],
                                   "message": outcome["message"], "retry": again,
                                   "timings": {k: round(outcome[k], 3) for k in ("cpu", "wall", "overhead")
                                               if k in outcome}})
                    failed[seed] = outcome["message"]
                    if again:
                        retried.append(seed)
                        todo.append(seed)
                if bar is not None:
                    finished = len(made) + len([s for s in failed if attempts[s] >= ATTEMPTS])
                    elapsed = time.perf_counter() - started
                    rate = len(made) / elapsed * 3600 if elapsed > 0 else 0.0
                    left = len(todo) + runner.busy
                    eta = _eta(elapsed / finished * left) if finished else "?"
                    note = (f"{finished}/{bar.total} seeds, {len(made)} made, "
                            f"{len([s for s in failed if attempts[s] >= ATTEMPTS])} failed, {rate:.0f}/h, ETA {eta}")
                    bar.update(finished, note)
        ended = True
    finally:
        if runner is not None:
            runner.close(abort=not ended)
        if bar is not None:
            bar.close()
    return Summary(len(seeds), made, skipped, failed, retried, time.perf_counter() - started, cpu, entries)


def summary_table(summary: Summary, out: Path) -> str:
    """The table printed at the end of a batch, then the seeds that failed with their messages."""
    met = [e["constraints"] for e in summary.entries]
    satisfied, total = sum(c["satisfied"] for c in met), sum(c["total"] for c in met)
    passed = sum(e["check"]["passed"] for e in summary.entries)
    made = len(summary.made)
    rows = [
        ["seeds", str(summary.seeds)],
        ["made now", str(made)],
        ["complete before (skipped)", str(len(summary.skipped))],
        ["failed (after a retry)", str(len(summary.failed))],
        ["tried again", str(len(set(summary.retried)))],
        ["constraints met (solver)", f"{satisfied}/{total} ({satisfied / total:.1%})" if total else "-"],
        ["check passed", f"{passed}/{made}" if made else "-"],
        ["time", f"{summary.seconds:.1f} s"],
        ["snippets per hour", f"{summary.per_hour:.0f}" if made else "-"],
        ["CPU seconds per snippet", f"{summary.cpu / made:.1f}" if made else "-"],
    ]
    text = format_table(["batch", str(out)], rows)
    for seed, message in sorted(summary.failed.items()):
        text += f"\nseed {seed} failed: {message}"
    return text + f"\nmanifest: {out / MANIFEST_FILE}"
