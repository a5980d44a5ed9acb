"""`opcount analyze` and `opcount derive` through click's CliRunner."""

import json
import os
import stat

import pandas as pd
import pytest


def test_json_schema_and_values(run):
    res = run("analyze", "--dof", "3", "--form", "paper", "--format", "json")
    assert res.exit_code == 0
    doc = json.loads(res.stdout)
    for key in ("dof", "form", "add_cost", "mul_cost", "joints", "centralized_cost", "max_joint_cost", "eta_d"):
        assert key in doc
    assert [(j["joint"], j["adds"], j["mults"], j["total_cost"]) for j in doc["joints"]] == [
        (1, 64, 104, 480), (2, 50, 78, 362), (3, 14, 22, 102)]
    assert doc["centralized_cost"] == 944 and round(doc["eta_d"], 2) == 0.66
    assert "paper" in res.stderr  # the one-line warning


def test_table_markdown_csv(run):
    res = run("analyze", "--dof", "3")
    assert res.exit_code == 0 and "124" in res.stdout and "194" in res.stdout
    md = run("analyze", "--dof", "3", "--format", "markdown").stdout
    assert md.startswith("| joint") and "| total" in md
    run("analyze", "--dof", "3", "--format", "csv", "--output", "out.csv")
    frame = pd.read_csv("out.csv", comment="#")
    assert list(frame["adds"]) == [124, 50, 14, 188]


def test_huge_counts_in_json_are_exact(run):
    doc = json.loads(run("analyze", "--dof", "40", "--format", "json").stdout)
    assert isinstance(doc["joints"][0]["adds"], int) and doc["joints"][0]["adds"] > 2**64


@pytest.mark.parametrize(
    "args",
    [["--dof", "0"], ["--dof", "-2"], ["--dof", "2.5"], ["--dof", "abc"], ["--dof", "100000"],
     ["--masses", "1,-2,3"], ["--masses", "1,nan,3"], ["--params", "missing.toml"],
     ["--dof", "3", "--add-cost", "-1"], ["--dof", "3", "--mul-cost", "x"],
     ["--dof", "2", "--masses", "1,2,3"], ["--dof", "3", "--output", "no/such/dir/out.json"],
     ["--dof", "3", "--output", "."]],
)
def test_bad_input_one_line_exit_2(run, args):
    res = run("analyze", *args)
    assert res.exit_code == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in res.stderr
    assert res.stdout == ""


def test_malformed_params_file_and_unwritable_output(run):
    with open("bad.toml", "w") as fh:
        fh.write("masses = [1, 2\n")
    assert run("analyze", "--params", "bad.toml").exit_code == 2
    os.mkdir("ro")
    os.chmod("ro", 0o500)
    try:
        if os.access("ro", os.W_OK):  # root ignores permissions
            pytest.skip("running as root: permissions are not enforced")
        res = run("analyze", "--dof", "3", "--output", "ro/out.json")
        assert res.exit_code == 2 and not os.listdir("ro")
    finally:
        os.chmod("ro", 0o700)


def test_existing_output_is_replaced_atomically(run):
    with open("out.json", "w") as fh:
        fh.write("old")
    assert run("analyze", "--dof", "2", "--format", "json", "-o", "out.json").exit_code == 0
    assert json.load(open("out.json"))["dof"] == 2
    assert [f for f in os.listdir(".") if f.endswith(".tmp")] == []


def test_derive_prints_torques(run):
    res = run("derive", "--dof", "2")
    assert res.exit_code == 0 and res.stdout.count("tau_") == 2
    assert "\\tau_{1}" in run("derive", "--dof", "2", "--latex").stdout
    assert run("derive", "--dof", "30").exit_code == 2
    assert "omega_30" in run("derive", "--dof", "30", "--program").stdout


def test_output_never_replaces_a_device_or_pipe(run):
    os.mkfifo("pipe")
    for target in ("/dev/null", "pipe", "."):
        res = run("analyze", "--dof", "2", "--format", "json", "-o", target)
        assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, target
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode) and stat.S_ISFIFO(os.stat("pipe").st_mode)


def test_output_through_a_symlink_keeps_the_link(run):
    with open("real.json", "w") as fh:
        fh.write("old")
    os.chmod("real.json", 0o600)
    os.symlink("real.json", "link.json")
    assert run("analyze", "--dof", "2", "--format", "json", "-o", "link.json").exit_code == 0
    assert os.path.islink("link.json") and json.load(open("real.json"))["dof"] == 2
    assert stat.S_IMODE(os.stat("real.json").st_mode) == 0o600  # the file's permissions survive


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_output_where_no_file_can_be_created(run):
    # /proc refuses new files even to root: the check passes os.access, the write itself fails.
    for args in (("analyze", "--dof", "2", "-o", "/proc/opcount-out.json"),
                 ("sweep", "--dof", "2..3", "--form", "cse", "--plot", "/proc/opcount-out.png")):
        res = run(*args)
        assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, args
        assert "Traceback" not in res.stderr
    with open("plain", "w") as fh:
        fh.write("x")
    assert run("analyze", "--dof", "2", "-o", "plain/out.json").exit_code == 2
