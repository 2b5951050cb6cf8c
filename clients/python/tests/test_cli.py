"""``python -m relit`` against a real server: info, a frame, an edit, usage and connection errors."""
import subprocess
import sys

import numpy as np

import relit
from conftest import RIG
from relit.png import decode


def run(*args, address=None):
    cmd = [sys.executable, "-m", "relit"] + (["--address", address] if address else []) + list(args)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def test_info_frame_and_edit(server, tmp_path):
    o = run("info", address=server.address)
    assert o.returncode == 0 and o.stdout.startswith("server relit") and "protocol 1" in o.stdout, o.stderr
    rig = tmp_path / "rig.json"
    rig.write_text(__import__("json").dumps(RIG))
    o = run("frame", "demo.exr", "--rig", str(rig), "--no-shadows", "--out", str(tmp_path / "a.png"), address=server.address)
    assert o.returncode == 0, o.stderr
    assert "wrote" in o.stdout and (tmp_path / "a.png").exists()
    o = run("edit", "demo.exr", "--rig", str(rig), "key", "intensity=60", "color=[1,0.5,0.25]", "--no-shadows",
            "--out", str(tmp_path / "b.png"), address=server.address)
    assert o.returncode == 0, o.stderr
    a, b = decode((tmp_path / "a.png").read_bytes()), decode((tmp_path / "b.png").read_bytes())
    assert a.shape == b.shape and not np.array_equal(a, b), "the edit changed the frame"
    # The same edit through the library gives the same pixels.
    with relit.connect(server.address) as c, c.open("demo.exr", no_shadows=True) as s:
        s.set_rig(RIG)
        s.edit("key", intensity=60, color=[1, 0.5, 0.25], ack=True)
        assert np.array_equal(s.frame("png").array, b)


def test_errors_name_what_was_wrong(server, tmp_path):
    rig = tmp_path / "rig.json"
    rig.write_text(__import__("json").dumps(RIG))
    o = run("edit", "demo.exr", "--rig", str(rig), "key", "intensity", "--out", str(tmp_path / "x.png"), address=server.address)
    assert o.returncode == 2 and "FIELD=VALUE" in o.stderr
    o = run("edit", "demo.exr", "--rig", str(rig), "key", "intensity=-5", "--no-shadows", "--out", str(tmp_path / "x.png"),
            address=server.address)
    assert o.returncode == 1 and "intensity" in o.stderr, o.stderr
    o = run("frame", "nothere.exr", "--rig", str(rig), "--out", str(tmp_path / "x.png"), address=server.address)
    assert o.returncode == 1 and "nothere.exr" in o.stderr, o.stderr
    o = run("info", address="127.0.0.1:1")
    assert o.returncode == 3 and "cannot connect to 127.0.0.1:1" in o.stderr, o.stderr
