"""``sph-bullet run --connect URL``: the run streams to a running Rerun server while it
simulates, with the same entities as the recording it writes alongside."""
import json
import os
import shutil
import signal
import socket
import subprocess
import time

import pytest

from sph_bullet.io.recorder import read_column, read_particles
from sph_bullet.tools.cli import main

SCENE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scenes",
                     "float.toml")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def rerun_server(tmp_path):
    """A headless Rerun server on 127.0.0.1 that saves what it receives: (url, saved path)."""
    exe = shutil.which("rerun")
    if exe is None:
        pytest.skip("the rerun executable (installed with rerun-sdk) is not on PATH")
    port = _free_port()
    saved = tmp_path / "received.rrd"
    # its own process group: ``rerun`` on PATH is a Python wrapper that starts the viewer's
    # binary as a child, which outlived the wrapper's termination (a server left running per
    # test run)
    proc = subprocess.Popen([exe, "--port", str(port), "--save", str(saved)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            preexec_fn=os.setpgrp)

    def stop():
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        proc.wait(timeout=10)

    deadline = time.monotonic() + 30
    while not _listening(port):
        if proc.poll() is not None or time.monotonic() > deadline:
            stop()
            pytest.skip("the Rerun server did not start")
        time.sleep(0.2)
    yield f"rerun+http://127.0.0.1:{port}/proxy", saved
    stop()
    deadline = time.monotonic() + 10
    while _listening(port) and time.monotonic() < deadline:  # the binary too, not the wrapper
        time.sleep(0.1)
    assert not _listening(port), f"the Rerun server on port {port} outlived the test"


def _listening(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
        return True
    except OSError:
        return False


def test_a_live_run_delivers_its_frames_to_the_viewer(rerun_server, tmp_path, capsys):
    url, saved = rerun_server
    out = tmp_path / "float.rrd"
    code = main(["run", SCENE, "--duration", "0.1", "--out", str(out), "--json",
                 "--connect", url])
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert code == 0 and summary["live"] == url and summary["frames"] >= 5
    t_file, x_file = read_particles(str(out))
    deadline = time.monotonic() + 30
    while True:  # the server writes what it receives as it comes
        t_live, x_live = read_particles(str(saved)) if saved.exists() else ([], [])
        if len(t_live) >= len(t_file) or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    assert len(t_live) == len(t_file) == summary["frames"]
    assert (x_live[-1] == x_file[-1]).all()
    _, boxes = read_column(str(saved), "bodies/box/base", "translation")
    assert len(boxes) == summary["frames"]  # the bodies' links too, not only particles


def test_connect_to_nothing_is_a_usage_error(capsys):
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    assert main(["run", SCENE, "--duration", "0.01", "--out", "", "--connect", url]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--connect" in err[0] and url in err[0]
