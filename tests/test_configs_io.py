"""The shared mechanisms under every command: typed configs (configs.py) and output paths (io_util.py)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tomllib

import pytest

from warpcatch import configs
from warpcatch.config import ThrowConfig
from warpcatch.errors import WarpcatchError
from warpcatch.io_util import atomic_path, command_outputs, json_text, keep_outputs, prepare_dir, prepare_file
from warpcatch.learn.ppo import PPOConfig
from warpcatch.tasks.reach import ReachConfig


# --- configs ------------------------------------------------------------------------------------
def test_nested_config_round_trips_through_toml_and_json():
    cfg = ReachConfig(throw=ThrowConfig(pos_half=(0.3, 0.2, 0.1)), workspace_travel_time=math.inf,
                      reward_weights=(10.0, 1.0, 2.0))
    back = configs.from_dict(ReachConfig, tomllib.loads(configs.to_toml(cfg)))
    assert back == cfg and back.throw.pos_half == (0.3, 0.2, 0.1)
    text = json_text(configs.to_dict(cfg))  # strict JSON: infinity travels as "inf"
    assert "Infinity" not in text
    assert configs.from_dict(ReachConfig, json.loads(text)) == cfg


def test_none_fields_leave_toml_and_come_back_as_default():
    cfg = PPOConfig(target_kl=None)
    assert "target_kl" not in configs.to_toml(cfg)
    assert configs.from_dict(PPOConfig, tomllib.loads(configs.to_toml(cfg))) == cfg
    assert configs.from_dict(PPOConfig, {"target_kl": 0.02}).target_kl == 0.02


@pytest.mark.parametrize("field,value,fault", [
    ("n_steps", 2.0, "expected an integer"),
    ("n_steps", True, "not true/false"),
    ("n_steps", 0, "must be >= 1"),
    ("learning_rate", math.nan, "not NaN"),
    ("learning_rate", math.inf, "finite"),
    ("learning_rate", 0.0, "must be > 0"),
    ("lr_schedule", "cosine", "one of linear, constant"),
    ("net_arch", (256, 0), "must be >= 1"),
    ("net_arch", "256", "expected a list"),
    ("normalize_obs", 1, "true or false"),
])
def test_a_config_checks_itself_when_built(field, value, fault):
    with pytest.raises(WarpcatchError, match=fault):
        PPOConfig(**{field: value})
    with pytest.raises(WarpcatchError, match=fault):  # replace() builds a new one, checked too
        dataclasses.replace(PPOConfig(), **{field: value})


def test_values_are_normalised():
    c = ReachConfig(reward_weights=[1, 2, 3], episode_time=2)
    assert c.reward_weights == (1.0, 2.0, 3.0) and isinstance(c.episode_time, float)
    assert ReachConfig(workspace_travel_time="inf").workspace_travel_time == math.inf


def test_errors_name_their_source():
    with pytest.raises(WarpcatchError, match=r"^run.toml: \[task\] episode_time = 'x': expected a number$"):
        configs.from_dict(ReachConfig, {"episode_time": "x"}, source="run.toml: [task]")
    with pytest.raises(WarpcatchError, match=r"^run.toml: \[task.throw\] pos_half = \[1, 2\]: expected 3 values"):
        configs.from_dict(ReachConfig, {"throw": {"pos_half": [1, 2]}}, source="run.toml: [task]")
    with pytest.raises(WarpcatchError, match=r"^--lr nan: must be a finite number, not NaN$"):
        configs.from_dict(PPOConfig, {"learning_rate": math.nan}, source=lambda k: "--lr")
    with pytest.raises(WarpcatchError, match=r"unknown ReachConfig option\(s\) colour"):
        configs.from_dict(ReachConfig, {"colour": 1})


def test_cross_field_rules():
    with pytest.raises(WarpcatchError, match="at least one weight"):
        ReachConfig(reward_weights=(0.0, 0.0, 0.0))
    with pytest.raises(WarpcatchError, match="low, high"):
        ReachConfig(target_x=(0.7, 0.25))


# --- output paths ----------------------------------------------------------------------------------
def test_a_failed_command_leaves_nothing(tmp_path):
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "keep.txt").write_text("mine")
    with pytest.raises(RuntimeError), command_outputs():
        prepare_dir(tmp_path / "a" / "b" / "c")
        prepare_file(tmp_path / "old" / "new.txt").write_text("x")
        with atomic_path(tmp_path / "old" / "atomic.json") as t:
            t.write_text("{}")
        raise RuntimeError("the work failed")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old"]
    assert sorted(p.name for p in (tmp_path / "old").iterdir()) == ["keep.txt"]


def test_kept_outputs_stay_after_a_later_failure(tmp_path):
    with pytest.raises(RuntimeError), command_outputs():
        prepare_dir(tmp_path / "run")
        (tmp_path / "run" / "last.pt").write_text("trained")
        keep_outputs()
        raise RuntimeError("failed after training")
    assert (tmp_path / "run" / "last.pt").read_text() == "trained"


def test_output_path_faults_are_found_before_work(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(WarpcatchError, match="exists and is not a folder"):
        prepare_dir(tmp_path / "f")
    with pytest.raises(WarpcatchError, match="is not a folder"):
        prepare_dir(tmp_path / "f" / "sub")
    with pytest.raises(WarpcatchError, match="is a folder"):
        prepare_file(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]


def test_temporary_files_of_killed_runs_are_swept(tmp_path):
    dead = 2 ** 22 + 12345  # above the largest pid Linux allows (2**22): no such process
    stale = tmp_path / f".model.pt.{dead}.abcd.tmp"
    stale.write_text("half")
    live = tmp_path / f".model.pt.{os.getpid()}.efgh.tmp"
    live.write_text("being written")
    with atomic_path(tmp_path / "model.pt") as t:
        t.write_text("whole")
    assert not stale.exists() and live.exists()
    assert (tmp_path / "model.pt").read_text() == "whole"


def test_json_stdout_sends_native_writes_to_stderr_and_keeps_the_document_on_stdout():
    """What native code writes to descriptor 1 inside json_stdout() (MuJoCo Warp's overflow
    warnings are printf) reaches stderr, also from a child process started inside it; what
    Python prints reaches stdout, and descriptor 1 is stdout again after the block."""
    import subprocess
    import sys

    code = (
        "import os, subprocess, sys\n"
        "from warpcatch.io_util import json_stdout\n"
        "with json_stdout():\n"
        "    os.write(1, b'native warning\\n')\n"
        "    subprocess.run([sys.executable, '-c', 'import os; os.write(1, b\"child warning\\\\n\")'])\n"
        "    print('{\"ok\": true}')\n"
        "os.write(1, b'after\\n')\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout == '{"ok": true}\nafter\n'
    assert "native warning" in r.stderr and "child warning" in r.stderr
