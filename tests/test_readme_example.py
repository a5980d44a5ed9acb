"""The README's example driver compiles against generated controllers and prints what the
derived dynamics says: at rest on the desired trajectory, every K_i and the central
controller give the gravity torques."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from opcount import PlanarArm, inverse_dynamics

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_main_c() -> str:
    text = README.read_text()
    section = text[text.index("### An example driver: `main.c`"):]
    return re.search(r"```c\n(.*?)```", section, re.S).group(1)


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler")
def test_readme_main_c_runs_and_gives_gravity_torques(tmp_path, run):
    out = tmp_path / "arm3"
    result = run("generate", "--dof", "3", "--out", str(out))
    assert result.exit_code == 0, result.output
    (tmp_path / "main.c").write_text(readme_main_c())
    cc = shutil.which("cc") or shutil.which("gcc")
    exe = tmp_path / "main"
    subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-I", str(out),
                    str(tmp_path / "main.c"), *map(str, sorted(out.glob("*.c"))),
                    "-lm", "-o", str(exe)], check=True, capture_output=True)
    lines = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split("\n")
    got = np.array([[float(x) for x in line.split()[1:]] for line in lines if line.startswith("tau_")])
    expected = inverse_dynamics(PlanarArm([10, 10, 10], [5, 6, 5], 9.81), [0.1, 0.2, 0.3], [0] * 3, [0] * 3)
    assert got.shape == (3, 2)
    np.testing.assert_allclose(got[:, 0], expected, rtol=1e-12)
    np.testing.assert_allclose(got[:, 1], expected, rtol=1e-12)
