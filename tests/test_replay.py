"""Replays: ``eval catch --record`` keeps throws step by step; ``warpcatch replay`` renders one to
MP4 and to a self-contained page, which a real headless Chromium draws (the scene checked in a
screenshot and in the page's own count of what it drew)."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

from warpcatch import cli
from warpcatch.evaluation.replay import load_record


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay") / "ev"
    argv = ["eval", "catch", "--scenario", "integrated", "--objects", "ball", "--trials", "2", "--record", "1",
            "--shards", "1", "--out", str(out), "--json"]
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert cli.main(argv) == 0
    return out, json.loads(buf.getvalue())


def test_eval_catch_keeps_the_first_throws_step_by_step(recorded):
    out, doc = recorded
    files = sorted((out / "records" / "integrated" / "ball").glob("*.npz"))
    assert [str(f) for f in files] == doc["records"] and len(files) == 1  # --record 1 of 2 throws
    rec = load_record(files[0])
    assert files[0].name == f"throw_0_{'caught' if rec['success'] else rec['failure']}.npz"
    T = len(rec["qpos"])
    assert 30 <= T <= 65 and rec["qpos"].shape == (T, 30) and rec["traj"].shape[:2] == rec["traj_valid"].shape
    assert rec["target"].shape == (T, 7) and rec["have"].any() and np.isfinite(rec["qpos"]).all()
    assert (0.0 <= rec["w_g"]).all() and (rec["w_g"] <= 1.0).all() and rec["w_g"][-1] > 0.5
    # the object flies towards the robot (x falls) until it is caught or lost
    assert rec["qpos"][0, 23] > rec["qpos"][T // 2, 23] and rec["object"] == "ball" and rec["scenario"] == "integrated"
    # the record's outcome is the evaluation's: the ball's success is this throw's and the other's
    assert doc["per_object_percent"]["ball"] >= (50.0 if rec["success"] else 0.0)
    assert doc["per_object_percent"]["ball"] <= (100.0 if rec["success"] else 50.0)
    assert doc["success_rate"] == pytest.approx(doc["success_percent"] / 100)  # units say themselves


def test_replay_renders_the_throw_to_mp4_and_a_page_chromium_draws(recorded, gl, tmp_path, capsys):
    import imageio.v2 as imageio

    out, doc = recorded
    src = doc["records"][0]
    argv = ["replay", src, "--mp4", str(tmp_path / "t.mp4"), "--html", str(tmp_path / "t.html"), "--json"]
    assert cli.main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    rec = load_record(src)
    r = imageio.get_reader(res["mp4"])
    frames = [f for f in r]
    assert r.get_meta_data()["fps"] == pytest.approx(12.5) and frames[0].shape == (480, 640, 3)
    assert len(frames) == len(rec["qpos"]) + 12  # each step, then the outcome held 1 s of video
    page = (tmp_path / "t.html").read_text()
    assert "<script" in page and "http" not in page.split("<script id=\"data\"")[0].lower()  # nothing fetched
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("no Chromium here (.ci/run installs Debian's chromium)")
    flags = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp_path / 'chrome'}", "--window-size=900,700", "--virtual-time-budget=4000"]
    k = len(rec["qpos"]) // 2
    url = f"file://{tmp_path / 't.html'}#frame={k}"
    dom = subprocess.run([*flags, "--dump-dom", url], capture_output=True, text=True, timeout=120).stdout
    assert f'data-frame="{k}"' in dom, dom[-500:]  # the page's script ran and drew step k
    drawn = int(dom.split('data-drawn="')[1].split('"')[0])
    assert drawn > 1000  # the robot's and the object's triangles
    shot = tmp_path / "shot.png"
    subprocess.run([*flags, f"--screenshot={shot}", url], capture_output=True, timeout=120)
    img = imageio.imread(shot)[..., :3].astype(int)
    r_, g_, b_ = img[..., 0], img[..., 1], img[..., 2]
    red = (r_ > 150) & (g_ < 80) & (b_ < 80)  # the object
    grey = (abs(r_ - g_) < 12) & (abs(g_ - b_) < 14) & (r_ > 60) & (r_ < 200)  # the robot
    blue = (b_ > 180) & (r_ < 80) & (g_ > 80) & (g_ < 150)  # the predicted trajectory
    assert red.sum() > 30 and grey.sum() > 3000 and blue.sum() > 20, (red.sum(), grey.sum(), blue.sum())
