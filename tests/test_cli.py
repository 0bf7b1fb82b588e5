import shutil
import subprocess
import sys


def test_demo_runs_and_prints_both_backends():
    exe = shutil.which("mjcyl")
    cmd = [exe] if exe else [sys.executable, "-m", "mjcyl.cli"]
    out = subprocess.run([*cmd, "demo", "--seconds", "0.6"], check=True, capture_output=True, text=True, timeout=120)
    assert "theta analytic" in out.stdout and "theta mujoco" in out.stdout
    assert "max |theta_mujoco - theta_analytic|" in out.stdout


def test_bad_cli_input_is_a_clear_error():
    out = subprocess.run([sys.executable, "-m", "mjcyl.cli", "demo", "--task", "x"], capture_output=True, text=True)
    assert out.returncode == 2 and "invalid choice" in out.stderr and "Traceback" not in out.stderr
