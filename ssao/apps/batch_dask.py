"""`ssao batch --scheduler`: the same tasks on a Dask distributed cluster.

Each scene's files are scattered once from the client, so workers need no shared
filesystem; each result comes back with its images encoded, and the client writes them. On
a worker, every task runs on one dedicated GL thread that owns a WorkerState (one Renderer,
the scene LRU) for the worker's life: an EGL context is current on one thread only, and a
Dask worker may run tasks on any of its threads. The `ssao-batch` worker plugin releases
it when the worker closes, and keeps it for the next batch until then."""
from __future__ import annotations

import contextlib
import logging
import os
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

from .batch_worker import SCENE_CACHE, Task, WorkerState, deferred_signals, digest, failure, lp_num_threads, scene_files
from ..errors import UserError

try:
    from distributed import WorkerPlugin
except ImportError:  # the client says what to install; workers always have distributed
    WorkerPlugin = object


@dataclass(frozen=True)
class SceneBundle:
    """A scene's files (ssao.apps.batch_worker.scene_files), scattered to the cluster once per batch."""

    sha: str
    files: dict


# --- on the worker ------------------------------------------------------------------------------

_lock = threading.Lock()
_gl_thread: ThreadPoolExecutor | None = None
_states: dict = {}  # (gl config, cache size) -> WorkerState, touched on the GL thread only


def _gl():
    global _gl_thread
    with _lock:
        if _gl_thread is None:
            _gl_thread = ThreadPoolExecutor(1, thread_name_prefix="ssao-gl")
        return _gl_thread


def _run(task: Task, bundle: SceneBundle, gl: dict, cache_size: int) -> dict:
    key = (tuple(sorted(gl.items())), cache_size)
    state = _states.get(key)
    if state is None:
        state = _states[key] = WorkerState(gl, cache_size)
    return state.run(task, bundle.files)


def render_task(task: Task, bundle: SceneBundle, gl: dict, cache_size: int) -> dict:
    """The Dask task: render on this worker's GL thread."""
    return _gl().submit(_run, task, bundle, gl, cache_size).result()


def _close_states():
    for state in _states.values():
        state.close()
    _states.clear()


class BatchPlugin(WorkerPlugin):
    """Releases the worker's Renderers when it closes. Idempotent: registered once, so the
    Renderers (and their compiled programs) last from one batch to the next."""

    name = "ssao-batch"
    idempotent = True

    def teardown(self, worker):
        global _gl_thread
        with _lock:
            pool, _gl_thread = _gl_thread, None
        if pool is not None:
            with contextlib.suppress(Exception):
                pool.submit(_close_states).result(timeout=30)
            pool.shutdown(wait=False)


# --- on the client -------------------------------------------------------------------------------

WORKER_WAIT_S = 20.0  # how long a batch waits for a scheduler's first worker
STALL_HOOK = "_SSAO_BATCH_TEST_STALL"  # tests: the LocalCluster's process never starts it (until its stdin closes)
QUIET_LOGGERS = ("distributed", "tornado", "asyncio")  # what Dask logs through while it shuts down


def _drop_dask_records(record: logging.LogRecord) -> bool:
    return not record.name.startswith(QUIET_LOGGERS)


def _handlers():
    seen = [logging.lastResort] if logging.lastResort else []
    for name in ("", *QUIET_LOGGERS):
        seen += [h for h in logging.getLogger(name).handlers if h not in seen]
    return seen


@contextlib.contextmanager
def _quiet(on: bool):
    """Yields a function that hides Dask's log records in this process from then until the
    block ends (the handlers' filters are put back)."""
    handlers: list = []

    def hush():
        if on and not handlers:
            handlers.extend(_handlers())
            for h in handlers:
                h.addFilter(_drop_dask_records)

    try:
        yield hush
    finally:
        for h in handlers:
            h.removeFilter(_drop_dask_records)


def serve_local_cluster(workers: int, lp_threads: int) -> None:
    """The LocalCluster's own process (`--scheduler local`): its scheduler address on stdout,
    then it runs until its stdin closes. The client starts it in a session of its own, so a
    Ctrl-C in the terminal reaches the client only, at any time, start-up included."""
    if os.environ.get(STALL_HOOK):
        sys.stdin.read()
        return
    from distributed import LocalCluster

    address = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # the workers' prints, if any, go to stderr, which the client reads
    with LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True, host="127.0.0.1",
                      scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},  # no fixed port
                      silence_logs=logging.WARNING,
                      env={"LP_NUM_THREADS": str(lp_threads)} if lp_threads else {}) as cluster:
        print(cluster.scheduler_address, file=address, flush=True)
        address.close()
        sys.stdin.read()


class _LocalClusterProcess:
    """serve_local_cluster in a child process (a session of its own); its log lines and its
    workers' are copied to `stream`, until its shutdown starts with `quiet_shutdown`."""

    def __init__(self, workers: int, stream, quiet_shutdown: bool):
        threads = lp_num_threads(workers) or 0
        self.stream = stream or sys.stderr
        self.quiet, self.quiet_shutdown = threading.Event(), quiet_shutdown
        self.proc = subprocess.Popen(
            [sys.executable, "-c", "import sys; from ssao.apps.batch_dask import serve_local_cluster; "
             "serve_local_cluster(int(sys.argv[1]), int(sys.argv[2]))", str(max(1, workers)), str(threads)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            start_new_session=True)
        self._relay = threading.Thread(target=self._copy_logs, name="ssao-dask-logs", daemon=True)
        self._relay.start()

    def _copy_logs(self):
        for line in self.proc.stderr:
            if not self.quiet.is_set():
                self.stream.write(line)
                self.stream.flush()

    def address(self) -> str:
        line = self.proc.stdout.readline().strip()  # Ctrl-C interrupts the wait
        if not line:
            code = self.proc.wait()
            self._relay.join(5)
            raise RuntimeError(f"the Dask LocalCluster did not start (exit code {code})")
        return line

    def close_starts(self) -> None:
        if self.quiet_shutdown:
            self.quiet.set()

    def close(self, interrupted: bool) -> None:
        """Closed as the cluster closes (its stdin), or at once after an error or Ctrl-C: a
        worker left without its parent process exits at once, and no job's result is wanted."""
        self.close_starts()
        with contextlib.suppress(OSError):
            self.proc.stdin.close()
        if interrupted:
            self.proc.kill()
        try:
            self.proc.wait(30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._relay.join(5)


def run_on_dask(scheduler: str, tasks: list[Task], done, *, workers: int = 1, gl: dict | None = None,
                cache_size: int = SCENE_CACHE, retries: int = 1, stream=None, quiet_shutdown: bool = False) -> None:
    """Render `tasks` on the cluster at `scheduler` (tcp://HOST:PORT), or on a LocalCluster of
    `workers` processes for "local"; `done(task, result)` runs here as each one ends. A task
    whose worker died goes again up to `retries` times. `stream`: where to say that a
    LocalCluster starts (and its log lines go). `quiet_shutdown`: Dask's own log lines are hidden
    while the client and a LocalCluster shut down (this process's, the LocalCluster's and its
    workers')."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise UserError("--scheduler needs Dask: pip install 'ssao[dask]'") from None
    gl = dict(gl or {})
    with _quiet(quiet_shutdown) as hush, contextlib.ExitStack() as stack:
        local = None
        if scheduler == "local":
            with deferred_signals():  # started and in the stack, or not started
                local = _LocalClusterProcess(workers, stream, quiet_shutdown)
                stack.push(lambda kind, *_: local.close(interrupted=kind is not None))
            print(f"starting a Dask LocalCluster of {max(1, workers)} worker{'s' if workers > 1 else ''}",
                  file=local.stream, flush=True)
            scheduler = local.address()

        def shutting_down():  # first on the way out, before the client closes
            hush()
            if local is not None:
                local.close_starts()

        try:
            # (Ctrl-C in one of Dask's sync() calls leaves a traceback in its loop; a remote
            # scheduler's connection may take its timeout, and Ctrl-C stops it at once)
            with deferred_signals() if local else contextlib.nullcontext():
                client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise UserError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        stack.enter_context(client)
        stack.callback(shutting_down)
        # Else the first scatter fails with "No valid workers found" after its timeout. Short
        # steps: Ctrl-C, held during each, stops the wait at the next.
        deadline = time.monotonic() + WORKER_WAIT_S
        while True:
            with deferred_signals():
                try:
                    client.wait_for_workers(1, timeout=max(0.01, min(0.25, deadline - time.monotonic())))
                    break
                except TimeoutError:
                    pass
            if time.monotonic() >= deadline:
                raise UserError(f"no Dask worker joined the scheduler at {scheduler} within {WORKER_WAIT_S:g} s: "
                                f"start some with `dask worker {scheduler} --nthreads 1`")
        with deferred_signals():
            client.register_plugin(BatchPlugin(), name=BatchPlugin.name)

        # one scatter per scene, released when its last task is in
        left: dict[str, int] = {}
        for t in tasks:
            left[t.scene_sha] = left.get(t.scene_sha, 0) + 1
        scattered: dict = {}

        def bundle(task: Task):
            fut = scattered.get(task.scene_sha)
            if fut is None or fut.status in ("lost", "error", "cancelled"):
                files = scene_files(task.plan.scene_path)
                if digest(files) != task.scene_sha:
                    raise UserError(f"scene {task.plan.scene_path} changed while the batch ran")
                fut = scattered[task.scene_sha] = client.scatter(SceneBundle(task.scene_sha, files), hash=False)
            return fut

        def submit(task: Task):
            return client.submit(render_task, task, bundle(task), gl, cache_size, pure=False,
                                 key=f"ssao-batch-{task.index}-{id(task):x}-{attempts.get(task.index, 0)}")

        attempts: dict[int, int] = {}
        futures: dict = {}
        for task in tasks:
            with deferred_signals():  # Ctrl-C in one of Dask's sync() calls leaves a traceback in its loop
                try:
                    futures[submit(task)] = task
                except UserError as exc:
                    done(task, failure(task.index, str(exc)))
        queue = as_completed(list(futures))
        for fut in queue:
            with deferred_signals():
                task = futures.pop(fut)
                try:
                    result = fut.result()
                except Exception as exc:  # the worker died or the cluster lost the task
                    attempts[task.index] = attempts.get(task.index, 0) + 1
                    n = attempts[task.index]
                    if n <= retries:
                        try:
                            again = submit(task)
                        except UserError as err:
                            result = failure(task.index, str(err))
                        else:
                            futures[again] = task
                            queue.add(again)
                            continue
                    else:
                        msg = (str(exc).splitlines() or [""])[0]
                        result = {**failure(task.index, f"Dask task failed on {n} attempt{'s' if n > 1 else ''}: "
                                                        f"{type(exc).__name__}: {msg}"), "attempts": n}
                else:
                    result["attempts"] = attempts.get(task.index, 0) + 1
                fut.release()
                done(task, result)
                left[task.scene_sha] -= 1
                if not left[task.scene_sha] and task.scene_sha in scattered:
                    scattered.pop(task.scene_sha).release()
