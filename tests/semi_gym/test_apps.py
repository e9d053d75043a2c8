"""The environment applications of ``semi_gym``: ``semi-play``, ``semi-record``, ``semi-fetch-demo``."""

from __future__ import annotations

import doctest
import os
import subprocess
import sys
import wave

import pytest

from semi_gym import fetch_demo, record


def test_play_without_a_display_exits_2_with_the_fix():
    pytest.importorskip("pygame")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    out = subprocess.run([sys.executable, "-m", "semi_gym.play", "--env", "SEMI/Paddle-AV-v0"], env=env,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "no display" in out.stderr and "Fix:" in out.stderr and "SDL_VIDEODRIVER=dummy" in out.stderr


def test_record_writes_a_gif_and_a_wav_of_the_steps(tmp_path, capsys):
    assert record.main(["--env", "SEMI/Paddle-AV-v0", "--out", str(tmp_path / "ep"), "--steps", "5", "--fmt", "gif"]) == 0
    gif, wav = tmp_path / "ep.gif", tmp_path / "ep.wav"
    assert gif.exists() and wav.exists()
    with wave.open(str(wav)) as w:
        assert w.getnframes() > 0
    printed = capsys.readouterr().out
    assert str(gif) in printed and str(wav) in printed


def test_fetch_demo_writes_labelled_png_and_gif(tmp_path):
    from PIL import Image

    assert fetch_demo.main(["--steps", "2", "--image-size", "16", "--out", str(tmp_path), "--quiet"]) == 0
    png = tmp_path / "FetchPush-RGBD-v0_rgbd.png"
    assert png.exists() and (tmp_path / "FetchPush-RGBD-v0_rgbd.gif").exists()
    image = Image.open(png)
    assert image.size == (2 * 16 * 3, 16 * 3 + 14)  # RGB | depth, enlarged 3x, under a title band


@pytest.mark.parametrize("script", ["semi-record", "semi-fetch-demo"])
def test_console_scripts_exit_0_on_success_and_print_no_result(tmp_path, script):
    """The console-script wrapper exits with main()'s value: 0, and nothing on stderr."""
    exe = os.path.join(os.path.dirname(sys.executable), script)
    args = {"semi-record": ["--env", "SEMI/Paddle-AV-v0", "--out", str(tmp_path / "ep"), "--steps", "3", "--fmt", "gif", "--quiet"],
            "semi-fetch-demo": ["--steps", "2", "--image-size", "16", "--out", str(tmp_path), "--quiet"]}[script]
    out = subprocess.run([exe, *args], capture_output=True, text=True, timeout=180,
                         env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
    assert out.returncode == 0, out.stderr
    assert out.stderr.strip() == "" and out.stdout.strip() == ""


@pytest.mark.parametrize("module", [record, fetch_demo], ids=lambda m: m.__name__)
def test_the_apps_docstring_examples_run(module):
    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0
