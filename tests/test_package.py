from __future__ import annotations

import subprocess
import sys


def test_core_import_is_light_and_exports_the_api():
    code = (
        "import sys; from adaptive_autonomy import infer_batch, HeadHandInference, Pose, Pipeline;"
        "heavy = [m for m in ('mujoco', 'viser', 'rospy', 'zenoh', 'rosbags') if m in sys.modules];"
        "print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_python_m_runs_the_cli():
    out = subprocess.run(
        [sys.executable, "-m", "adaptive_autonomy", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0 and "0.1.0" in out.stdout
