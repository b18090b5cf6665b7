"""The one place where tasks register by name.

Each entry names the task class and its config dataclass (its defaults) as
``"module:attribute"`` strings, imported on first use, so listing tasks costs nothing and a
shard process can build a task from plain, picklable arguments::

    task = make_task("reach", num_envs=256, seed=0, episode_time=1.5)

Options are the config dataclass's fields; an unknown option is a clear error.
"""

from __future__ import annotations

import importlib

from warpcatch.errors import WarpcatchError

# name -> (task class, config dataclass); add grasp / gate / catch here
TASKS: dict[str, tuple[str, str]] = {
    "reach": ("warpcatch.tasks.reach:ReachTask", "warpcatch.tasks.reach:ReachConfig"),
    "catch": ("warpcatch.tasks.catch:CatchTask", "warpcatch.tasks.catch:CatchConfig"),
    "gate": ("warpcatch.tasks.gate:GateTask", "warpcatch.tasks.gate:GateConfig"),
}


def _resolve(ref: str):
    mod, _, attr = ref.partition(":")
    return getattr(importlib.import_module(mod), attr)


def register(name: str, task_ref: str, config_ref: str) -> None:
    """Add (or replace) a task: ``"module:Class"`` of the task and of its config dataclass."""
    TASKS[name] = (task_ref, config_ref)


def task_names() -> list[str]:
    return sorted(TASKS)


def _spec(name: str):
    if name not in TASKS:
        raise WarpcatchError(f"unknown task {name!r}; known tasks: {', '.join(task_names())}")
    return TASKS[name]


def task_class(name: str):
    return _resolve(_spec(name)[0])


def config_class(name: str):
    return _resolve(_spec(name)[1])


def make_config(name: str, **options):
    """The task's config: paper defaults with ``options`` (field=value, plain data or typed) replaced.

    Unknown options and values the config does not accept are one-line errors.
    """
    from warpcatch.configs import from_dict

    return from_dict(config_class(name), options, source=f"task {name!r}")


def make_task(name: str, num_envs: int, device: str = "cpu", seed: int = 0, config=None, **options):
    """Build task ``name`` over ``num_envs`` worlds on ``device``.

    ``config`` (the task's config dataclass) or ``options`` (its fields) set the task up;
    without either it has the config's defaults (the paper's values where the paper gives
    one, ours elsewhere: docs/architecture.md).
    """
    if config is None:
        config = make_config(name, **options)
    elif options:
        from warpcatch.configs import from_dict

        config = from_dict(type(config), options, base=config, source=f"task {name!r}")
    return task_class(name)(num_envs=num_envs, device=device, seed=seed, config=config)
