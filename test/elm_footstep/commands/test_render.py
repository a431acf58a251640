"""The render command without an OpenGL backend: a clear message, and the plots are still written."""
import os
import subprocess
import sys


def test_render_without_gl_writes_plots(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    env["MUJOCO_GL"] = "glfw"  # needs a display: unusable here, like a machine without EGL/OSMesa
    out = tmp_path / "render"
    proc = subprocess.run(
        [sys.executable, "-m", "elm_footstep.cli", "render", "--out", str(out), "--duration", "2.2",
         "--push-time", "1.5", "--ball-time", "1.9"],
        env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "no OpenGL backend" in proc.stdout
    assert (out / "velocity_tracking.png").stat().st_size > 10_000
    assert (out / "footholds.png").stat().st_size > 10_000
    assert not (out / "rollout.mp4").exists()


def test_render_names_a_bad_policy_before_writing_anything(tmp_path):
    import pytest

    from elm_footstep.cli import main

    for spec in ("nope", str(tmp_path / "missing.slfn")):
        with pytest.raises(SystemExit) as exc:
            main(["render", "--policy", spec, "--out", str(tmp_path / "out")])
        assert str(exc.value).startswith("render: --policy: ")
    assert not (tmp_path / "out").exists()
