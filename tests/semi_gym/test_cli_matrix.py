"""Every console command against every kind of user mistake: exit 2, one line, a did-you-mean, nothing written.

Each command's ``main(argv)`` runs in this process (seconds for the whole matrix); the console
scripts' own exit codes are checked by one subprocess test each (here and in ``test_apps.py``).
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from semi_gym import explore, fetch_demo, play, probe, record

COMMANDS = {"semi-explore": explore.main, "semi-probe": probe.main, "semi-record": record.main,
            "semi-fetch-demo": fetch_demo.main, "semi-play": play.main}

#: (command, mistake) -> (argv with {out} for the output folder, what the one line must contain)
MISTAKES = {
    ("semi-explore", "unknown id"): (["--env", "SEMI/Padle-AV-v0", "--out", "{out}"], "'SEMI/Paddle-AV-v0'"),
    ("semi-explore", "option key"): (["--env", "SEMI/Paddle-AV-v0", "--env-kwargs", '{"incongruty": 0.2}',
                                      "--out", "{out}"], "did you mean 'incongruity'"),
    ("semi-explore", "reward name"): (["--env", "SEMI/Paddle-AV-v0", "--reward", "icn", "--out", "{out}"],
                                      "did you mean 'icm'"),
    ("semi-explore", "bad JSON"): (["--env-kwargs", "{image_size: 3}", "--out", "{out}"], "not valid JSON"),
    ("semi-explore", "bad number"): (["--steps", "many", "--out", "{out}"], "invalid int value"),
    ("semi-probe", "unknown id"): (["--env", "SEMI/Padle-AV-v0", "--out", "{out}"], "'SEMI/Paddle-AV-v0'"),
    ("semi-probe", "option key"): (["--env", "SEMI/Paddle-AV-v0", "--env-kwargs", '{"incongruty": 0.2}',
                                    "--out", "{out}"], "did you mean 'incongruity'"),
    ("semi-probe", "reward name"): (["--env", "SEMI/Paddle-AV-v0", "--rewards", "semi-pa,icn", "--quick",
                                     "--out", "{out}"], "did you mean 'icm'"),
    ("semi-probe", "reward option"): (["--env", "SEMI/Paddle-AV-v0", "--rewards", "semi-pa", "--quick",
                                       "--reward-kwargs", '{"batchsize": 8}', "--out", "{out}"],
                                      "did you mean 'batch_size'"),
    ("semi-probe", "bad JSON"): (["--env-kwargs", "[1, 2]", "--out", "{out}"], "expected a JSON object"),
    ("semi-probe", "bad number"): (["--train-steps", "0", "--out", "{out}"], "--train-steps must be >= 1"),
    ("semi-record", "unknown id"): (["--env", "SEMI/Padle-AV-v0", "--out", "{out}/ep"], "'SEMI/Paddle-AV-v0'"),
    ("semi-record", "option key"): (["--env", "SEMI/Paddle-AV-v0", "--out", "{out}/ep", "--env-kwargs", '{"image_sise": 32}'],
                                    "did you mean 'image_size'"),
    ("semi-record", "bad JSON"): (["--env", "SEMI/Paddle-AV-v0", "--out", "{out}/ep", "--env-kwargs", "{"], "not valid JSON"),
    ("semi-record", "bad number"): (["--env", "SEMI/Paddle-AV-v0", "--out", "{out}/ep", "--steps", "0"], "--steps must be at least 1"),
    ("semi-fetch-demo", "unknown id"): (["--env", "SEMI/FetchPsh-RGBD-v0", "--out", "{out}"],
                                        "'SEMI/FetchPush-RGBD-v0'"),
    ("semi-fetch-demo", "bad number"): (["--steps", "0", "--out", "{out}"], "--steps must be at least 1"),
    ("semi-play", "unknown id"): (["--env", "SEMI/Padle-AV-v0"], "'SEMI/Paddle-AV-v0'"),
    ("semi-play", "bad number"): (["--env", "SEMI/Paddle-AV-v0", "--scale", "0"], "--scale must be >= 1"),
}


@pytest.mark.parametrize(("command", "mistake"), sorted(MISTAKES), ids=lambda v: str(v))
def test_a_mistake_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, command, mistake):
    argv, expected = MISTAKES[(command, mistake)]
    out = tmp_path / "out"
    argv = [a.replace("{out}", str(out)) for a in argv]
    try:
        rc = COMMANDS[command](argv)
    except SystemExit as exc:  # argparse's own errors (a bad number or JSON in an option's type)
        rc = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    message = [line for line in err if not line.startswith("usage:") and not line.startswith(" ")]
    assert len(message) == 1, err
    assert expected in message[0] and "error" in message[0], message[0]
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_explore_console_script_exit_code_for_a_mistake(tmp_path):
    exe = os.path.join(os.path.dirname(sys.executable), "semi-explore")
    res = subprocess.run([exe, "--env", "SEMI/Padle-AV-v0", "--out", str(tmp_path / "o")], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 2 and "did you mean" in res.stderr.lower() and not (tmp_path / "o").exists()


def test_probe_console_script_exit_code_for_a_mistake(tmp_path):
    exe = os.path.join(os.path.dirname(sys.executable), "semi-probe")
    res = subprocess.run([exe, "--rewards", "icn", "--out", str(tmp_path / "o")], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 2 and "did you mean 'icm'" in res.stderr and not (tmp_path / "o").exists()
