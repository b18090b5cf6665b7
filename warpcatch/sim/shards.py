"""Spread worlds over worker processes, one simulator shard each, so every core works.

Warp's CPU kernels run on one thread; two processes of N worlds each use two cores. A
:class:`ShardPool` starts one process per shard; each builds its object from a factory
(``"module:callable"`` plus keyword arguments, so nothing unpicklable crosses the process
boundary) and answers method calls. :meth:`ShardPool.call` sends the same call to every shard
(or one argument per shard) and gathers the results in shard order; the shards run in parallel.
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
import os
import sys
import traceback
from collections.abc import Sequence
from typing import Any

from warpcatch.errors import WarpcatchError


def _resolve(factory: str):
    mod, _, name = factory.partition(":")
    return getattr(importlib.import_module(mod), name)


SPAWN_HINT = ("shards start with multiprocessing's spawn method, which imports your script again in each "
              "shard: put the code that makes the VecEnv under `if __name__ == \"__main__\":`")


def _worker(conn, factory: str, kwargs: dict, env: dict):
    import signal

    # Ctrl-C is the parent's to handle (it closes the pool); a shard printing its own
    # KeyboardInterrupt traceback would only add noise to the one line the parent prints
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.update(env)
    try:
        obj = _resolve(factory)(**kwargs)
        conn.send(("ok", None))
    except BaseException as e:  # report construction faults to the parent
        conn.send(("err", f"{type(e).__name__}: {e}\n{traceback.format_exc()}"))
        return
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        if msg is None:
            return
        method, args, kw = msg
        try:
            out = getattr(obj, method)(*args, **kw)
            conn.send(("ok", out))
        except BaseException as e:
            conn.send(("err", f"{type(e).__name__}: {e}"))


class ShardPool:
    """``len(kwargs_list)`` worker processes, each holding ``factory(**kwargs)``."""

    def __init__(self, factory: str, kwargs_list: Sequence[dict], env: dict | None = None):
        if getattr(mp.current_process(), "_inheriting", False):
            # a shard process re-importing a script that has no main guard: leave quietly and let
            # the parent say why in one line (SPAWN_HINT), instead of multiprocessing's traceback
            sys.exit(3)
        ctx = mp.get_context("spawn")
        self._conns, self._procs = [], []
        # one Warp/torch thread per process: the processes are the parallelism
        env = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", **(env or {})}
        for kw in kwargs_list:
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(child, factory, dict(kw), env), daemon=True)
            p.start()
            self._conns.append(parent)
            self._procs.append(p)
        errors = [self._recv(i, "while starting") for i in range(len(self._conns))]
        bad = [e for s, e in errors if s != "ok"]
        if bad:
            self.close()
            raise WarpcatchError(f"a simulator shard failed to start: {bad[0].splitlines()[0]}")

    @property
    def nshard(self) -> int:
        return len(self._conns)

    def call(self, method: str, *args, per_shard: Sequence[tuple] | None = None, **kw) -> list[Any]:
        """Call ``method`` on every shard in parallel; ``per_shard`` gives each its own args."""
        for i, c in enumerate(self._conns):
            try:
                c.send((method, tuple(per_shard[i]) if per_shard is not None else args, kw))
            except (BrokenPipeError, ConnectionError, EOFError, OSError):
                self._died(i, f"before {method}()")
        results = [self._recv(i, f"in {method}()") for i in range(len(self._conns))]
        for status, val in results:
            if status != "ok":
                raise WarpcatchError(f"simulator shard: {val}")
        return [v for _, v in results]

    def _recv(self, i: int, when: str):
        try:
            return self._conns[i].recv()
        except (EOFError, ConnectionError, OSError):
            self._died(i, when)

    def _died(self, i: int, when: str):
        p = self._procs[i]
        p.join(timeout=2)
        code = p.exitcode
        self.close()
        hint = f"; {SPAWN_HINT}" if code == 3 else ""
        raise WarpcatchError(f"simulator shard {i} (pid {p.pid}) died {when} (exit code {code}){hint}")

    def close(self) -> None:
        for c in self._conns:
            try:
                c.send(None)
            except (BrokenPipeError, OSError):
                pass
        for p in self._procs:
            p.join(timeout=10)
            if p.is_alive():
                p.terminate()
        self._conns, self._procs = [], []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):  # pragma: no cover - best effort
        if getattr(self, "_procs", None):
            self.close()
