"""The Ray backend (``--ray auto|ADDRESS``) of ``eval catch|table1``, ``data flights|quality`` and the
PPO training commands' environment shards.

The counterpart of :mod:`warpcatch.sim.shards` past one machine. :func:`ray_session` joins
(or starts) a cluster; a :class:`RayPool` holds one actor per CPU Ray offers, each built from
a factory (a class, or ``"module:Class"``) as a shard would be, and :meth:`RayPool.run` runs
a list of keyed tasks (``(key, args)``) on them, one task per actor at a time, and returns
``{key: result}``. A worker process that dies is restarted (its constructor runs again) and
its task retried (``max_task_retries``); the result is stored under the task's key, so a
retried task replaces, never adds. A task that still fails is one line
(:class:`~warpcatch.errors.WarpcatchError`): the worker's own error when it raised one, else
what Ray says.

Callers define the tasks so that the results do not depend on which actor ran a task or in
which order (each task seeds itself): a Ray run then equals the local run (``tests/test_ray.py``).

:class:`RayShardPool` is :class:`~warpcatch.sim.shards.ShardPool`'s interface (``call``,
``nshard``, ``close``) over Ray actors, one per shard of a VecEnv, so ``warpcatch train reach|grasp
|gate --ray ADDRESS`` steps its worlds on the cluster's CPUs instead of local processes. A shard
holds live episodes, which a restarted actor could not rebuild, so a shard that dies is one line
(not retried); the shards' seeds are the local run's, so a Ray run steps the same worlds.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from warpcatch.errors import WarpcatchError

RAY_HINT = "--ray needs Ray: pip install 'warpcatch[ray]'"
_HOST_PORT = re.compile(r"^(ray://)?[A-Za-z0-9_.\-\[\]:]*[A-Za-z0-9\]]:(\d{1,5})$")


def ray_address(text: str) -> str:
    """argparse type of ``--ray``: ``auto``, ``HOST:PORT`` (a node of the cluster, GCS port) or
    ``ray://HOST:PORT`` (Ray Client)."""
    if text == "auto":
        return text
    m = _HOST_PORT.match(text)
    if not m or not 0 < int(m.group(2)) < 65536:
        raise argparse.ArgumentTypeError(f"expected auto, HOST:PORT or ray://HOST:PORT, got {text!r}")
    return text


def add_ray_argument(p: argparse.ArgumentParser, tasks: str) -> None:
    p.add_argument("--ray", type=ray_address, default=None, metavar="auto|ADDRESS",
                   help=f"run the {tasks} on Ray: auto (a running cluster, else a local one) or a cluster "
                   "address (HOST:6379, ray://HOST:10001); needs warpcatch[ray]")


def _ray():
    try:
        import ray
    except ImportError:
        raise WarpcatchError(RAY_HINT) from None
    return ray


def worker_env() -> dict:
    """The environment the workers need to see what this process sees (the user catalog)."""
    from warpcatch.assets.objects import USER_CATALOG_ENV

    return {k: os.environ[k] for k in (USER_CATALOG_ENV, "WARPCATCH_DATA", "WARPCATCH_OBJECTS") if k in os.environ}


def _probe(address: str, timeout: float = 5.0) -> None:
    """A cluster address that nothing answers on is one line now, not Ray's minute of retries."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as e:
        raise WarpcatchError(f"--ray {address}: no Ray cluster there ({e.strerror or e})") from None


@contextlib.contextmanager
def ray_session(address: str) -> Iterator[dict | None]:
    """Connected to Ray for the block: ``address`` "auto" (a running cluster, else a local one
    started here and shut down after) or a cluster address. Reentrant: inside an open session
    (or after the caller's own ``ray.init``) it joins that one. Yields the runtime env the
    actors get (the user catalog's variables)."""
    ray = _ray()
    env = worker_env()
    runtime_env = {"env_vars": env} if env else None
    started = False
    if not ray.is_initialized():
        if address != "auto":
            _probe(address)
        try:
            ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
        except ConnectionError:
            if address != "auto":
                raise WarpcatchError(f"--ray {address}: no Ray cluster there") from None
            ray.init(runtime_env=runtime_env, log_to_driver=False, include_dashboard=False)
        started = True
    try:
        yield runtime_env
    finally:
        if started:
            ray.shutdown()


def ray_get(get, refs, who: str, what: str, died: str = ""):
    """``get(refs)`` with Ray's faults as one line: a worker's own WarpcatchError as it is, any
    other error it raised, or its death (``died`` says what followed)."""
    ray = _ray()
    try:
        return get(refs)
    except ray.exceptions.RayTaskError as e:
        cause = getattr(e, "cause", None)
        if isinstance(cause, WarpcatchError):
            raise WarpcatchError(str(cause)) from None
        text = " ".join(str(cause if cause is not None else e).split())
        raise WarpcatchError(f"{who} failed {what}: {type(cause).__name__}: {text}") from None
    except ray.exceptions.RayActorError as e:
        first = (str(e).strip().splitlines() or [""])[0]
        raise WarpcatchError(f"{who} died {what}{died} ({first})") from None


def _resolve(factory):
    if isinstance(factory, str):
        import importlib

        mod, _, name = factory.partition(":")
        return getattr(importlib.import_module(mod), name)
    return factory


def _cpus() -> int:
    return int(_ray().available_resources().get("CPU", 0))


class RayPool:
    """``size`` actors of ``factory(**kwargs)`` (default: one per CPU Ray offers, at most
    ``ntasks``), one CPU each. Use inside :func:`ray_session`."""

    def __init__(self, factory, kwargs: dict, ntasks: int | None = None, size: int | None = None,
                 runtime_env: dict | None = None, max_task_retries: int = 3):
        ray = _ray()
        cls = _resolve(factory)
        self.name = getattr(cls, "__name__", str(factory))
        self._cpus_before = _cpus()
        n = size if size is not None else max(1, self._cpus_before)
        if ntasks is not None:
            n = min(n, max(1, int(ntasks)))
        self.size = max(1, int(n))
        # a worker that dies: its actor is restarted and its task retried, up to max_task_retries times
        remote = ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=max_task_retries)(cls)
        opts = {"runtime_env": runtime_env} if runtime_env else {}
        self.actors = [remote.options(**opts).remote(**kwargs) for _ in range(self.size)]
        try:  # construction faults (a bad checkpoint, say) as one line, before any task
            self._get(ray.get, [a.__ray_ready__.remote() for a in self.actors], "while starting")
        except BaseException:
            self.close()
            raise

    def _get(self, get, refs, what: str):
        return ray_get(get, refs, f"Ray worker {self.name}", what, " and was not brought back")

    def run(self, method: str, tasks: Sequence[tuple[Any, tuple]],
            progress: Callable[[Any, Any], None] | None = None) -> dict:
        """Run ``getattr(actor, method)(*args)`` for every ``(key, args)`` of ``tasks`` (keys
        unique), at most one task per actor at a time; ``{key: result}``. ``progress(key,
        result)`` is called as each task finishes."""
        ray = _ray()
        keys = [k for k, _ in tasks]
        if len(set(keys)) != len(keys):
            raise ValueError("RayPool.run: task keys must be unique")
        todo = list(tasks)[::-1]
        running: dict = {}  # object ref -> (key, actor)
        done: dict = {}

        def submit(actor):
            key, args = todo.pop()
            running[getattr(actor, method).remote(*args)] = (key, actor)

        for actor in self.actors[:len(todo)]:
            submit(actor)
        while running:
            ready, _ = ray.wait(list(running), num_returns=1)
            key, actor = running.pop(ready[0])
            res = self._get(ray.get, ready[0], f"in {method}() of task {key!r}")
            done[key] = res  # keyed: a task Ray retried is stored once
            if progress is not None:
                progress(key, res)
            if todo:
                submit(actor)
        return done

    def close(self, wait_s: float = 10.0) -> None:
        """Kill the actors and wait (up to ``wait_s``) until Ray offers their CPUs again, so a
        pool started next sees them."""
        ray = _ray()
        for a in getattr(self, "actors", []):
            with contextlib.suppress(Exception):
                ray.kill(a)
        self.actors = []
        t0 = time.time()
        while _cpus() < self._cpus_before and time.time() - t0 < wait_s:
            time.sleep(0.1)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# --- the environment shards of a training run, as Ray actors -----------------------------------
class _ShardActor:
    """One shard: ``factory(**kwargs)``, answering method calls (as a shard process does)."""

    def __init__(self, factory: str, kwargs: dict, env: dict):
        os.environ.update(env)
        self.obj = _resolve(factory)(**kwargs)

    def call(self, method: str, args: tuple, kw: dict):
        return getattr(self.obj, method)(*args, **kw)


class RayShardPool:
    """``len(kwargs_list)`` Ray actors, each holding ``factory(**kwargs)``, one CPU each, on the
    cluster at ``address`` (``auto``: a running one, else a local one for the pool's life)."""

    def __init__(self, factory: str, kwargs_list: Sequence[dict], address: str, env: dict | None = None):
        ray = _ray()
        self._session = ray_session(address)
        runtime_env = self._session.__enter__()
        self.actors = []
        self._cpus_before = _cpus()
        try:
            # one Warp/torch thread per shard: the shards are the parallelism (as local shard processes)
            env = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", **(env or {})}
            opts = {"runtime_env": runtime_env} if runtime_env else {}
            remote = ray.remote(num_cpus=1, max_restarts=0)(_ShardActor)
            self.actors = [remote.options(**opts).remote(factory, dict(kw), env) for kw in kwargs_list]
            self._get([a.__ray_ready__.remote() for a in self.actors], "while starting")
        except BaseException:
            self.close()
            raise

    @property
    def nshard(self) -> int:
        return len(self.actors)

    def _get(self, refs, when: str):
        return ray_get(_ray().get, refs, "Ray simulator shard", when)

    def call(self, method: str, *args, per_shard: Sequence[tuple] | None = None, **kw) -> list[Any]:
        """Call ``method`` on every shard in parallel; ``per_shard`` gives each its own args."""
        refs = [a.call.remote(method, tuple(per_shard[i]) if per_shard is not None else args, kw)
                for i, a in enumerate(self.actors)]
        return self._get(refs, f"in {method}()")

    def close(self, wait_s: float = 10.0) -> None:
        """Kill the actors, wait (up to ``wait_s``) until Ray offers their CPUs again, and leave a
        cluster the pool started."""
        ray = _ray()
        for a in self.actors:
            with contextlib.suppress(Exception):
                ray.kill(a)
        if self.actors:
            t0 = time.time()
            while _cpus() < self._cpus_before and time.time() - t0 < wait_s:
                time.sleep(0.1)
        self.actors = []
        session, self._session = getattr(self, "_session", None), None
        if session is not None:
            session.__exit__(None, None, None)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
