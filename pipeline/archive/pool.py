"""Where an archive's tasks run: a local pool of worker processes, or a Dask cluster.

Both run ``fn(task)`` for a list of tasks and report each task's end, in completion order, to
``on_done(i, result)`` or, when the task is lost, to ``on_lost(i, why)``. With ``on_progress``
they run ``fn(task, report)`` instead: what the task passes to ``report(news)`` while it runs
reaches ``on_progress(i, news)`` in the parent at once (a progress bar that moves per take,
not per batch): over the worker's pipe on the local pool, as Dask events
(``Worker.log_event`` to a topic of this run the client subscribes to) on a cluster. A task is lost when
it raised (the archive's task never does: it turns every take's failure into a row) or when
its worker died :data:`MAX_TRIES` times while running it; a task whose worker died fewer times
is run again on another worker (a Dask scheduler does this itself, up to its
``distributed.scheduler.allowed-failures``, 3 by default).

:class:`LocalPool` keeps one pipe per worker process (``spawn``ed, so nothing of the parent's
threads or torch state is inherited) and hands each idle worker the next task, so the pool
knows which task a worker held when it died, and a dead worker takes only its own pipe with
it. Workers ignore SIGINT (the parent decides), end cleanly on SIGTERM (a derived file being
written is dropped, not left half-written), and get SIGTERM from the kernel when the parent
dies, even by ``kill -9`` (Linux ``PR_SET_PDEATHSIG``), so no orphan goes on writing.
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import multiprocessing
import os
import signal
import socket
import sys
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from multiprocessing import connection
from multiprocessing.context import SpawnContext
from types import FrameType
from typing import Any

from demoreel.pipeline.derived.provenance import code_version
from demoreel.schemas.errors import InputError
from demoreel.schemas.threads import ONE_THREAD

MAX_TRIES = 3
# One core per worker: numpy's OpenBLAS would otherwise start a thread per core in every
# worker (4 threads fighting over 2 cores made 2 workers slower than 1). Dask's nanny sets
# the same for its workers (distributed.nanny.pre-spawn-environ).
WORKER_ENVIRON = ONE_THREAD
STOP_GRACE_S = 10.0  # how long stopping workers get to drop their temporary files before SIGKILL

# Dask's nanny starts its workers with MALLOC_TRIM_THRESHOLD_=65536 (to hand freed memory back
# to the system); glibc then also fixes its mmap threshold at 128 KiB, so every array above that
# is mapped and unmapped again on each free, its pages faulted in anew: a local worker given
# the same variable took 14% more CPU per take (22.3 against 19.6 s for 25 takes). A task on a
# Dask worker puts glibc's usual behaviour back first: blocks up to 32 MiB from the heap, the
# heap trimmed past 64 MiB free (mallopt's M_MMAP_THRESHOLD and M_TRIM_THRESHOLD).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_heap_set = False

OnDone = Callable[[int, Any], None]
OnLost = Callable[[int, str], None]
OnProgress = Callable[[int, Any], None]
PROGRESS = "progress"  # a worker's message that is news of its task, not its end


class _Stop(BaseException):
    """Raised in a worker by SIGTERM: unwinds (temporary files are removed) and ends it."""


_stopping = False  # in a worker: SIGTERM came (whatever it interrupts then fails quietly)


def _raise_stop(signum: int, frame: FrameType | None) -> None:
    global _stopping
    _stopping = True
    raise _Stop


def _die_with_parent(parent_pid: int) -> None:
    """Ask the kernel for SIGTERM when the parent dies (Linux); end now if it already has."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            pr_set_pdeathsig = 1
            ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)
    if os.getppid() != parent_pid:
        raise _Stop


def _worker_main(conn: connection.Connection, parent_pid: int) -> None:
    """A worker process: run each ``(fn, task, news)`` received (``news``: ``fn`` gets a
    ``report`` that sends ``("progress", news)`` back), send back ``("ok", result)`` or
    ``("raised", why)``; ``None`` or a closed pipe ends it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _raise_stop)
    try:
        _die_with_parent(parent_pid)
        while True:
            msg = conn.recv()
            if msg is None:
                return
            fn, task, news = msg
            try:
                reply = ("ok", fn(task, lambda item: conn.send((PROGRESS, item))) if news else fn(task))
            except Exception as err:
                reply = ("raised", f"{err.__class__.__name__}: {err}")
            conn.send(reply)
    except (EOFError, OSError):  # the parent closed its end: done
        return
    except BaseException:
        # SIGTERM (from the parent, or from the kernel as the parent died) may interrupt any
        # code, an import inside unpickling a task included, which then raises another error
        # than _Stop: the with blocks have dropped what was being written, so the worker goes
        # without a word (no traceback on the user's terminal) and without its exit handlers
        if _stopping or os.getppid() != parent_pid:
            os._exit(0)
        raise


@contextlib.contextmanager
def _environ(values: dict[str, str]) -> Iterator[None]:
    """``os.environ`` with ``values`` while a child is started (it copies the environment)."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class _Worker:
    def __init__(self, ctx: SpawnContext) -> None:
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_main, args=(child, os.getpid()), daemon=True)
        with _environ(WORKER_ENVIRON):
            self.process.start()
        child.close()

    def reply(self) -> tuple[str, Any] | None:
        """Its answer, or None when it died without one."""
        try:
            if self.conn.poll():
                return self.conn.recv()
        except (EOFError, OSError):
            pass
        except Exception:  # a reply cut off mid-way does not unpickle
            pass
        return None

    def why_dead(self) -> str:
        self.process.join(1.0)
        code = self.process.exitcode
        if code is not None and code < 0:
            return f"killed by {signal.Signals(-code).name}"
        return f"exit status {code}"

    def close(self) -> None:
        self.conn.close()


class LocalPool:
    """``workers`` worker processes on this machine, started when :meth:`run` needs them."""

    def __init__(self, workers: int) -> None:
        self.workers = max(1, int(workers))
        self._ctx = multiprocessing.get_context("spawn")

    def __enter__(self) -> LocalPool:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def run(
        self,
        fn: Callable[..., Any],
        tasks: Sequence[Any],
        on_done: OnDone,
        on_lost: OnLost,
        on_progress: OnProgress | None = None,
    ) -> None:
        """Run ``fn`` over ``tasks`` in order of the list, as workers come free."""
        queue = collections.deque(range(len(tasks)))
        tries: collections.Counter[int] = collections.Counter()
        idle = [_Worker(self._ctx) for _ in range(min(self.workers, len(tasks)))]
        busy: dict[_Worker, int] = {}
        try:
            while queue or busy:
                while idle and queue:
                    w, i = idle.pop(), queue.popleft()
                    try:
                        w.conn.send((fn, tasks[i], on_progress is not None))
                        busy[w] = i
                    except OSError:  # it died idle: replace it, the task was never started
                        queue.appendleft(i)
                        w.close()
                        idle.append(_Worker(self._ctx))
                # connection.wait hands back the pipe ends and sentinels, typed as any it waits on
                by_handle: dict[Any, _Worker] = {h: w for w in busy for h in (w.conn, w.process.sentinel)}
                handles = connection.wait(list(by_handle))
                ready = {by_handle[h] for h in handles}
                for w in ready:
                    i = busy[w]
                    reply = w.reply()
                    while reply is not None and reply[0] == PROGRESS:
                        if on_progress is not None:
                            on_progress(i, reply[1])
                        reply = w.reply()
                    if reply is not None:
                        del busy[w]
                        (on_done if reply[0] == "ok" else on_lost)(i, reply[1])
                        idle.append(w)
                        continue
                    if w.process.sentinel not in handles and w.process.is_alive():
                        continue  # only news so far: it is still at work
                    del busy[w]
                    tries[i] += 1
                    why = w.why_dead()
                    w.close()
                    if tries[i] < MAX_TRIES:
                        queue.appendleft(i)
                    else:
                        on_lost(i, f"its worker process died {tries[i]} times (last {why})")
                    if queue:
                        idle.append(_Worker(self._ctx))
        except BaseException:
            _stop(list(busy) + idle)
            raise
        _finish(idle)


def _finish(workers: list[_Worker]) -> None:
    """Tell idle workers to end and wait for them."""
    for w in workers:
        with contextlib.suppress(OSError):
            w.conn.send(None)
    for w in workers:
        w.process.join(STOP_GRACE_S)
        if w.process.is_alive():
            w.process.kill()
        w.close()


def _stop(workers: list[_Worker]) -> None:
    """SIGTERM every worker (each drops the file it is writing), SIGKILL what is left after
    :data:`STOP_GRACE_S`."""
    for w in workers:
        if w.process.is_alive():
            w.process.terminate()
    deadline = time.monotonic() + STOP_GRACE_S
    for w in workers:
        w.process.join(max(0.0, deadline - time.monotonic()))
        if w.process.is_alive():
            w.process.kill()
            w.process.join()
        w.close()


def plain_heap() -> None:
    """glibc's usual heap in this process, once (Linux; elsewhere nothing)."""
    global _heap_set
    if _heap_set or not sys.platform.startswith("linux"):
        return
    _heap_set = True
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None)
        libc.mallopt(_M_MMAP_THRESHOLD, 32 << 20)
        libc.mallopt(_M_TRIM_THRESHOLD, 64 << 20)


def _on_dask_worker(fn: Callable[..., Any], task: Any, topic: str | None = None, i: int = 0) -> Any:
    """A task on a Dask worker: ``fn(task)``, or with a ``topic`` ``fn(task, report)`` whose
    news goes out as events of that topic, ``[i, news]``."""
    plain_heap()
    if topic is None:
        return fn(task)
    from distributed import get_worker

    worker = get_worker()
    return fn(task, lambda news: worker.log_event(topic, [i, news]))


# How long a scheduler has to answer a connection with its handshake: a Dask scheduler
# sends it at once; a server that waits for a request (HTTP) or an address nothing answers
# at would otherwise hold the client until its own timeouts, and a tracebacks of its own.
PROBE_S = 5.0
_MAX_HANDSHAKE = 1 << 20  # bytes a scheduler's handshake takes at most (it is a few hundred)


def probe_scheduler(address: str, timeout_s: float = PROBE_S) -> None:
    """``InputError`` at once unless a Dask scheduler listens at a ``tcp://`` address: the
    connection is refused or not answered, nothing comes back within ``timeout_s`` (an HTTP
    server waits for a request), or what comes back is not the length of a Dask handshake."""
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, location = parse_address(address)
        host, port = parse_host_port(location)
    except (ValueError, TypeError):
        raise InputError(address, "", "not a Dask scheduler address (tcp://HOST:PORT)") from None
    if scheme != "tcp":
        return
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:
            head = b""
            while len(head) < 8:
                part = sock.recv(8 - len(head))
                if not part:
                    break
                head += part
    except ConnectionRefusedError:
        raise InputError(address, "", "no Dask scheduler answers there (connection refused)") from None
    except TimeoutError:
        raise InputError(
            address, "", f"no Dask scheduler answers there (nothing within {timeout_s:g} s of connecting)"
        ) from None
    except OSError as err:
        raise InputError(address, "", f"no Dask scheduler answers there ({err.strerror or err})") from None
    if len(head) < 8 or not 0 < int.from_bytes(head, "little") <= _MAX_HANDSHAKE:
        raise InputError(address, "", "what answers there does not speak Dask's protocol (not a Dask scheduler)")


class DaskPool:
    """The workers of a running Dask distributed scheduler at ``address``.

    Connecting checks that every worker runs the same demoreel code as this process (the
    derived files' provenance records the code; a worker with other code would make files the
    next run thinks out of date); ``InputError`` naming the address otherwise.
    """

    def __init__(self, address: str, timeout_s: float = 10.0) -> None:
        from distributed import Client

        probe_scheduler(address)
        try:
            self.client = Client(address, timeout=f"{timeout_s}s", set_as_default=False)
        except Exception as err:  # whatever the client raises for a peer that is not a scheduler
            raise InputError(address, "", f"no Dask scheduler answers there ({err.__class__.__name__})") from None
        try:
            self.client.wait_for_workers(1, timeout=timeout_s)
            ours = code_version()
            for worker, theirs in sorted(self.client.run(code_version).items()):
                if theirs != ours:
                    raise InputError(
                        address, f"worker {worker}", f"runs demoreel {theirs}, this is {ours}: install the same code"
                    )
            self.workers = sum(self.client.nthreads().values())
        except (OSError, TimeoutError) as err:
            self.client.close()
            raise InputError(address, "", f"the cluster has no worker ({err.__class__.__name__})") from None
        except BaseException:
            self.client.close()
            raise

    def __enter__(self) -> DaskPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.client.close()

    def run(
        self,
        fn: Callable[..., Any],
        tasks: Sequence[Any],
        on_done: OnDone,
        on_lost: OnLost,
        on_progress: OnProgress | None = None,
    ) -> None:
        """Submit every task (not cached: each run does its work) and collect them as they end;
        on an interrupt the tasks not started are cancelled (running ones finish on their
        workers: their derived files are written whole or not at all). News reaches
        ``on_progress`` on the client's own thread, as the events arrive."""
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        topic = None
        if on_progress is not None:
            topic = f"demoreel-progress-{uuid.uuid4().hex}"
            self.client.subscribe_topic(topic, lambda event: on_progress(*event[1]))
        futures = {self.client.submit(_on_dask_worker, fn, t, topic, i, pure=False): i for i, t in enumerate(tasks)}
        try:
            for fut in as_completed(futures, loop=self.client.loop):  # our client, not a default one
                i = futures[fut]
                try:
                    result = fut.result()
                except KilledWorker:
                    on_lost(i, "Dask gave up on it: every worker that ran it died (KilledWorker)")
                except Exception as err:
                    on_lost(i, f"{err.__class__.__name__}: {err}")
                else:
                    on_done(i, result)
        except BaseException:
            self.client.cancel(list(futures))
            raise
        finally:
            if topic is not None:
                self.client.unsubscribe_topic(topic)
