"""Many renders: the engine of `ssao batch`.

The client (the `ssao batch` process) validates every job with `ssao render`'s own code
(ssao.apps.plan.plan), skips those the manifest says are done, and hands the rest to
workers: local processes (LocalPool) or Dask workers (ssao.apps.batch_dask). Each worker keeps one
Renderer (so each program compiles once) and an LRU of recently used scenes, renders, and
sends back each image already encoded in its file format. Only the client writes: outputs
atomically (ssao.images.io.write_files), then one manifest line per job, so an interrupted run
leaves every job either recorded with its outputs in place or not recorded at all."""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from ..errors import UserError
from ..version import ssao_version
from .batch_worker import (SCENE_CACHE, Task, WorkerState, deferred_signals, digest, failure,  # noqa: F401
                           llvmpipe_threads, lp_num_threads, scene_files, worker_name)

MANIFEST = "manifest.jsonl"
CRASH_HOOK = "_SSAO_BATCH_TEST_CRASH"  # tests: a local worker exits hard once, when this file is absent


# --- scene files and keys ---------------------------------------------------------------


def file_digest(path) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def folder_digest(folder) -> str:
    """sha256 over every file under a folder (a --glsl-dir)."""
    root = Path(folder)
    return digest({p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()})


def job_key(job: dict, scene_sha: str | None, extra: dict | None = None) -> str:
    """The resume key: the job itself, the scene's content hash and the ssao version (plus
    what else changes the images: a preset file's contents, a --glsl-dir's)."""
    blob = json.dumps({"job": job, "scene_sha256": scene_sha, "ssao_version": ssao_version(), **(extra or {})},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


# --- jobs --------------------------------------------------------------------------------

@dataclass
class Job:
    """One jobs-file line: its JSON, the validated plan (or the error that stopped it) and its key."""

    line: int
    spec: dict
    plan: object | None           # ssao.apps.plan.RenderPlan
    error: str | None
    key: str
    scene_sha: str | None

    @property
    def label(self) -> str:
        scene = self.spec.get("scene", "nave")
        return f"line {self.line} ({scene})"


# --- local worker processes ----------------------------------------------------------------

def _worker_main(conn, gl: dict, lp_threads: int | None, cache_size: int) -> None:
    """A local worker process: one GL context for its life, one task at a time."""
    if lp_threads:
        os.environ["LP_NUM_THREADS"] = str(lp_threads)  # before Mesa starts its threads
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the client's to handle
    state = WorkerState(gl, cache_size)
    try:
        state.renderer  # noqa: B018 - a missing driver stops the batch before any job
    except UserError as exc:
        conn.send(("fatal", str(exc).splitlines()[0]))
        return
    except Exception as exc:
        conn.send(("fatal", f"internal error: {type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", None))
    crash = os.environ.get(CRASH_HOOK)
    try:
        while True:
            try:
                task = conn.recv()
            except EOFError:
                break
            if task is None:
                break
            if crash and not os.path.exists(crash):
                Path(crash).touch()
                os._exit(70)
            conn.send(("result", state.run(task)))
    finally:
        state.close()


@dataclass
class _Slot:
    proc: object
    task: Task | None = None
    ready: bool = False


class LocalPool:
    """`workers` spawned processes, each fed one task at a time over its own pipe, so a
    worker that dies is known with the task it held: that task goes back to the queue up to
    `retries` times and a new worker takes the dead one's place."""

    def __init__(self, workers: int, gl: dict, *, retries: int = 0, cache_size: int = SCENE_CACHE):
        self.workers = max(1, int(workers))
        self.gl, self.retries, self.cache_size = gl, int(retries), cache_size
        self.lp_threads = lp_num_threads(self.workers)

    def run(self, tasks: list[Task], done) -> None:
        """Render every task; `done(task, result)` runs in this process as each one ends."""
        import multiprocessing as mp
        from multiprocessing.connection import wait

        ctx = mp.get_context("spawn")  # fresh interpreters: no GL state forked
        pending = deque(tasks)
        attempts: dict[int, int] = {}
        slots: dict = {}

        def start():
            mine, theirs = ctx.Pipe()
            proc = ctx.Process(target=_worker_main, args=(theirs, self.gl, self.lp_threads, self.cache_size),
                               name="ssao-batch-worker", daemon=True)
            proc.start()
            theirs.close()
            slots[mine] = _Slot(proc)

        def feed(conn):
            slot = slots[conn]
            if pending:
                slot.task = pending.popleft()
                conn.send(slot.task)
            else:
                retire(conn)

        def retire(conn):
            slot = slots.pop(conn)
            with contextlib.suppress(OSError):
                conn.send(None)
            slot.proc.join(10)
            if slot.proc.is_alive():
                slot.proc.terminate()
            conn.close()

        def died(conn):
            slot = slots.pop(conn)
            slot.proc.join()
            code = slot.proc.exitcode
            conn.close()
            if not slot.ready:
                raise UserError(f"a batch worker exited with code {code} before it was ready")
            task = slot.task
            if task is not None:
                attempts[task.index] = attempts.get(task.index, 0) + 1
                if attempts[task.index] <= self.retries:
                    pending.appendleft(task)
                else:
                    n = attempts[task.index]
                    done(task, {**failure(task.index, f"worker crashed (exit code {code}) on {n} attempt"
                                                       f"{'s' if n > 1 else ''}"), "attempts": n})
            if pending and len(slots) < self.workers:
                start()

        for _ in range(min(self.workers, len(pending))):
            start()
        ok = False
        try:
            while slots:
                sentinels = {s.proc.sentinel: c for c, s in slots.items()}
                ready = wait(list(slots) + list(sentinels))
                for conn in [c for c in list(slots) if c in ready]:
                    try:
                        kind, payload = conn.recv()
                    except (EOFError, OSError):
                        died(conn)
                        continue
                    slot = slots[conn]
                    if kind == "fatal":
                        raise UserError(payload)
                    if kind == "result":
                        task, slot.task = slot.task, None
                        payload["attempts"] = attempts.get(task.index, 0) + 1
                        done(task, payload)
                    slot.ready = True
                    feed(conn)
                for s in ready:
                    conn = sentinels.get(s)
                    if conn in slots:  # exited without a message left to read
                        died(conn)
            ok = True
        finally:
            for conn in list(slots):
                if ok:
                    retire(conn)
                else:  # interrupted or failed: stop at once; unrecorded jobs stay unrecorded
                    slot = slots.pop(conn)
                    slot.proc.terminate()
                    slot.proc.join(5)
                    conn.close()


# --- manifest --------------------------------------------------------------------------------

class Manifest:
    """DIR/manifest.jsonl: one JSON record a job run (key, status, outputs, timings, error),
    appended with one write and an fsync each; the last record of a key counts. Torn or
    superseded lines are dropped by an atomic rewrite when a batch starts. The folder is
    locked while a batch runs in it. A folder (or manifest) that does not exist yet is made
    with the first record (`open`), so a batch stopped before any job ends leaves no trace;
    `extra_files` (name -> text) are written beside it then."""

    def __init__(self, folder, extra_files: dict | None = None):
        self.folder = Path(folder)
        self.path = self.folder / MANIFEST
        self.extra_files = dict(extra_files or {})
        self.latest: dict[str, dict] = {}
        self._writers: dict | None = None  # output path -> key, made on first use
        self._lock = self._fd = None
        if not self.folder.is_dir():
            return
        self._take_lock()
        lines = 0
        if self.path.exists():
            try:
                text = self.path.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as exc:
                self.close()
                raise UserError(f"cannot read {self.path}: {exc}") from None
            for raw in text.splitlines():
                lines += 1
                try:
                    rec = json.loads(raw)
                except ValueError:
                    continue  # a line torn by a crash mid-write
                if isinstance(rec, dict) and isinstance(rec.get("key"), str):
                    self.latest.pop(rec["key"], None)
                    self.latest[rec["key"]] = rec
            if lines != len(self.latest):
                from ..images.io import write_text

                write_text(self.path, "".join(self._line(r) for r in self.latest.values()))

    def _take_lock(self) -> None:
        import fcntl

        self._lock = os.open(self.folder, os.O_RDONLY)
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(self._lock)
            self._lock = None
            raise UserError(f"another ssao batch is running in {self.folder}") from None

    def open(self) -> None:
        """Make the folder, the manifest and the extra files if need be (idempotent)."""
        if self._fd is not None:
            return
        if self._lock is None:
            try:
                self.folder.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise UserError(f"cannot make folder {self.folder}: {exc.strerror}") from None
            self._take_lock()
        if self.extra_files:
            from ..images.io import write_text

            for name, text in self.extra_files.items():
                write_text(self.folder / name, text)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)

    @staticmethod
    def _line(record: dict) -> str:
        return json.dumps(record, sort_keys=True) + "\n"

    def _writer(self, path) -> str | None:
        """The key of the latest ok record that wrote this output path."""
        if self._writers is None:
            root = os.path.abspath(self.folder)
            self._writers = {}
            for rec in self.latest.values():  # oldest first: a later job writing a path takes it over
                if rec.get("status") == "ok" and isinstance(rec.get("outputs"), dict):
                    for rel in rec["outputs"].values():
                        self._writers[os.path.join(root, rel)] = rec["key"]
        return self._writers.get(os.path.abspath(path))

    def done(self, key: str, paths) -> bool:
        """Whether the job with this key succeeded before, all its outputs still exist, and no
        other job wrote one of them since (a setting changed and changed back)."""
        rec = self.latest.get(key)
        return bool(rec and rec.get("status") == "ok"
                    and all(os.path.isfile(p) and self._writer(p) == key for p in paths))

    def append(self, record: dict) -> None:
        self.open()
        os.write(self._fd, self._line(record).encode())  # one write: a line is whole or torn, never mixed
        os.fsync(self._fd)
        self.latest.pop(record["key"], None)
        self.latest[record["key"]] = record
        self._writers = None

    def close(self) -> None:
        for name in ("_fd", "_lock"):
            fd = getattr(self, name, None)
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
                setattr(self, name, None)


# --- progress --------------------------------------------------------------------------------

class Progress:
    """A tqdm bar (ETA, jobs/s) where the stream is a terminal; a plain line per job otherwise."""

    def __init__(self, total: int, stream=None, *, tty: bool | None = None):
        self.stream = stream or sys.stderr
        self.total, self.count, self.failed = total, 0, 0
        self.bar = None
        is_tty = self.stream.isatty() if tty is None else tty
        if is_tty and total:
            try:
                from tqdm import tqdm
            except ImportError:  # plain lines, as for a log file
                tqdm = None
            if tqdm is not None:
                self.bar = tqdm(total=total, unit="job", file=self.stream, dynamic_ncols=True, smoothing=0.1)

    def update(self, text: str, ok: bool) -> None:
        self.count += 1
        self.failed += not ok
        if self.bar is not None:
            if not ok:
                self.bar.write(text, file=self.stream)
            self.bar.update(1)
            if self.failed:
                self.bar.set_postfix(failed=self.failed)
        else:
            width = len(str(self.total))
            print(f"[{self.count:>{width}}/{self.total}] {text}", file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# --- the run -----------------------------------------------------------------------------------

@dataclass
class Summary:
    total: int = 0
    rendered: int = 0
    skipped: int = 0
    failed: list = field(default_factory=list)  # (label, error)
    seconds: float = 0.0

    @property
    def exit_code(self) -> int:
        return 1 if self.failed else 0


def _rel(path, folder: Path) -> str:
    """A path as the manifest shows it: relative to --out when inside it."""
    p = Path(os.path.abspath(path))
    try:
        return p.relative_to(os.path.abspath(folder)).as_posix()
    except ValueError:
        return str(p)


def _make_folders(paths, root: Path) -> None:
    """The folders of the outputs inside `root` (those outside it must exist already)."""
    root_abs = os.path.abspath(root)
    for p in paths:
        folder = os.path.dirname(os.path.abspath(p))
        if folder == root_abs or folder.startswith(root_abs.rstrip(os.sep) + os.sep):
            try:
                os.makedirs(folder, exist_ok=True)
            except OSError as exc:
                raise UserError(f"cannot make folder {folder}: {exc.strerror}") from None


def run_batch(jobs: list[Job], out_dir, *, workers: int = 1, scheduler: str | None = None, retries: int = 1,
              gl: dict | None = None, cache_size: int = SCENE_CACHE, stream=None, tty: bool | None = None,
              extra_files: dict | None = None, quiet_shutdown: bool = False) -> Summary:
    """Run validated jobs; writes outputs and DIR/manifest.jsonl. Returns the summary.

    DIR and the outputs' folders in it are made as the first job is recorded, so an error
    before that (a cluster that cannot be reached, a missing GL driver) leaves nothing on
    disk; `extra_files` (name -> text) go beside the manifest then. `quiet_shutdown`: with
    `scheduler`, hide Dask's own log lines while the cluster shuts down (the command line
    says in one line why it stopped)."""
    from ..images import io as images

    out = Path(out_dir)
    gl = gl or {}
    stream = stream or sys.stderr
    summary = Summary(total=len(jobs))
    manifest = Manifest(out, extra_files)
    version = ssao_version()
    try:
        todo: list[Job] = []
        early: list[Job] = []
        for job in jobs:
            if job.plan is None:
                early.append(job)
            elif manifest.done(job.key, job.plan.paths.values()):
                summary.skipped += 1
            else:
                todo.append(job)
        progress = Progress(len(todo) + len(early), stream, tty=tty)

        def record(job: Job, result: dict, attempts: int) -> None:
            paths = job.plan.paths if job.plan is not None else {}
            ok, error = result["ok"], result["error"]
            t0 = time.perf_counter()
            hashes = {}
            with deferred_signals():
                manifest.open()  # --out first: made and locked before anything is written in it
                if ok:
                    by_path = dict(result["outputs"])
                    try:
                        _make_folders(paths.values(), out)
                        images.write_files([(p, by_path[p]) for p in paths.values()])
                        hashes = {k: hashlib.sha256(by_path[p]).hexdigest() for k, p in paths.items()}
                    except UserError as exc:
                        ok, error = False, str(exc).splitlines()[0]
                timings = dict(result.get("timings") or {})
                if ok:
                    timings["write_s"] = time.perf_counter() - t0
                manifest.append({
                    "line": job.line, "key": job.key, "status": "ok" if ok else "failed", "job": job.spec,
                    "scene_sha256": job.scene_sha, "ssao_version": version,
                    "outputs": {k: _rel(p, out) for k, p in paths.items()} if ok else {},
                    "sha256": hashes, "timings": timings, "error": error, "attempts": attempts,
                    "worker": result.get("worker", ""), "gl_threads": result.get("gl_threads"),
                    "finished": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                })
            if ok:
                summary.rendered += 1
                progress.update(f"ok     {job.label} -> {_rel(job.plan.output, out)}", True)
            else:
                summary.failed.append((job.label, error))
                progress.update(f"FAILED {job.label}: {error}", False)

        start = time.perf_counter()
        try:
            epoch = os.environ.get("SOURCE_DATE_EPOCH")
            tasks = [Task(i, job.plan, job.scene_sha, epoch, version) for i, job in enumerate(todo)]

            def done(task: Task, result: dict) -> None:
                record(todo[task.index], result, result.get("attempts", 1))

            if tasks and scheduler:
                from .batch_dask import run_on_dask

                run_on_dask(scheduler, tasks, done, workers=workers, gl=gl, cache_size=cache_size, retries=retries,
                            stream=stream, quiet_shutdown=quiet_shutdown)
            elif tasks:
                LocalPool(workers, gl, retries=retries, cache_size=cache_size).run(tasks, done)
            for job in early:  # last: a cluster that cannot be reached or a driver missing records nothing
                record(job, failure(-1, job.error), 0)
            manifest.open()  # (every job was up to date: DIR exists; the extra files are rewritten)
        finally:
            summary.seconds = time.perf_counter() - start
            progress.close()
    finally:
        manifest.close()
    order = {job.label: job.line for job in jobs}
    summary.failed.sort(key=lambda f: order.get(f[0], 0))  # the summary in the file's order
    return summary
