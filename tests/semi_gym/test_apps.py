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
    out = subprocess.run([sys.executable, "-m", "semi_gym.play", "SEMI/Paddle-AV-v0"], env=env,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "no display" in out.stderr and "Fix:" in out.stderr and "SDL_VIDEODRIVER=dummy" in out.stderr


def test_record_writes_a_gif_and_a_wav_of_the_steps(tmp_path, capsys):
    paths = record.main(["SEMI/Paddle-AV-v0", str(tmp_path / "ep"), "--steps", "5", "--fmt", "gif"])
    assert set(paths) == {"gif", "wav"} and all(p.exists() for p in paths.values())
    with wave.open(str(paths["wav"])) as w:
        assert w.getnframes() > 0
    printed = capsys.readouterr().out
    assert str(paths["gif"]) in printed and str(paths["wav"]) in printed


def test_fetch_demo_writes_png_and_gif_and_refuses_zero_steps(tmp_path):
    summary = fetch_demo.main(["--steps", "2", "--size", "16", "--out", str(tmp_path), "--quiet"])
    assert summary["steps"] == 2 and os.path.exists(summary["png"]) and os.path.exists(summary["gif"])
    with pytest.raises(SystemExit) as exc:
        fetch_demo.main(["--steps", "0", "--out", str(tmp_path)])
    assert exc.value.code == 2


@pytest.mark.parametrize("module", [record, fetch_demo], ids=lambda m: m.__name__)
def test_the_apps_docstring_examples_run(module):
    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0
