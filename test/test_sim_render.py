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
