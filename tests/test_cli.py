import shutil
import subprocess
import sys


def test_demo_writes_the_video_and_phase_portrait_and_prints_the_comparison(tmp_path):
    exe = shutil.which("mjcyl")
    cmd = [exe] if exe else [sys.executable, "-m", "mjcyl.cli"]
    out = subprocess.run([*cmd, "demo", "--out-dir", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    for row in ("DQN (shipped policy)", "DP optimum (mujoco)", "paper's RL (DQN)", "paper's SU (swing-up + LQR)"):
        assert row in out.stdout
    assert (tmp_path / "demo.mp4").stat().st_size > 10_000
    assert (tmp_path / "demo_phase.png").stat().st_size > 10_000
    assert f"wrote {tmp_path / 'demo.mp4'}" in out.stdout and "frames at 30 fps, 640 x 480" in out.stdout


def test_bad_cli_input_is_a_clear_error():
    out = subprocess.run([sys.executable, "-m", "mjcyl.cli", "demo", "--task", "x"], capture_output=True, text=True)
    assert out.returncode == 2 and "invalid choice" in out.stderr and "Traceback" not in out.stderr
