"""Every command of the README on another machine: the Husky-class base with a UR5
(models/examples/husky_ur5.toml, nv = 16), as a user with that robot would run them, one after
the other on what the previous wrote (a copy of the model file in a scratch folder, so that
regeneration writes beside the copy)."""
from __future__ import annotations

import json
import shutil
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from derive.model import ROOT, load_model
from ssmm.cli import main

SOURCE = ROOT / "models" / "examples" / "husky_ur5.toml"


@pytest.fixture(scope="module")
def husky(tmp_path_factory):
    """A copy of the model file (and its URDF folder) in a scratch folder, the working folder."""
    d = tmp_path_factory.mktemp("husky")
    shutil.copy(SOURCE, d / SOURCE.name)
    shutil.copytree(SOURCE.parent / "husky_ur5", d / "husky_ur5")
    return d, d / SOURCE.name


def _json_out(capsys) -> dict:
    """The JSON a command printed last (one line, or an indented block)."""
    out = capsys.readouterr().out.strip()
    last = out.splitlines()[-1]
    return json.loads(last if last.startswith("{") else out[out.rindex("\n{") + 1:] if "\n{" in out else out)


def test_every_readme_command_on_the_husky_ur5(husky, capsys, monkeypatch):
    d, model = husky
    monkeypatch.chdir(d)
    m = ["--model", str(model)]
    joints = load_model(model).joint_names
    assert len(joints) == 10

    # derive and emit beside the model; check it; the main job (regenerate, simulate, the NMPC task)
    assert main(["regenerate", *m]) == 0
    assert (d / "generated" / "husky_ur5" / "c" / "ssmm_husky_ur5.c").is_file()
    assert main(["check", *m]) == 0
    assert not (ROOT / "generated" / "husky_ur5").exists()
    capsys.readouterr()
    assert main(["demo", *m]) == 0
    out = capsys.readouterr().out
    assert "NMPC, husky_ur5 task" in out and " 0 violations" in out, out

    # the model as URDF and as MJCF: every joint, MuJoCo loads it with the same mass
    assert main(["urdf", *m, "--out", "h.urdf"]) == 0
    urdf = {j.get("name") for j in ET.parse(d / "h.urdf").getroot().iter("joint") if j.get("type") != "fixed"}
    assert set(joints) <= urdf
    assert main(["mjcf", *m, "--out", "h.xml"]) == 0
    mj = mujoco.MjModel.from_xml_path(str(d / "h.xml"))
    assert mj.nv == 16 and mj.nu == 10

    # simulate (ssmm and MuJoCo), plots and the view page
    assert main(["simulate", *m, "--scenario", "straight", "--duration", "20", "--out", "s.csv",
                 "--plot", "figs", "--view"]) == 0
    header = (d / "s.csv").read_text().splitlines()[0].split(",")
    assert {f"{p}_{j}" for p in ("q", "dq", "tau") for j in joints} <= set(header), header
    assert list((d / "figs").glob("*.png")) and list(d.glob("**/*_view.html"))
    assert main(["simulate", *m, "--engine", "mujoco", "--scenario", "straight", "--duration", "2",
                 "--out", "mj.csv"]) == 0
    assert main(["view", "s.csv", *m, "--out", "v.html"]) == 0
    assert (d / "v.html").stat().st_size > 10_000

    # residual and identification of its own log: nothing missing; the report
    capsys.readouterr()
    assert main(["residual", "s.csv", *m, "--json"]) == 0
    res = _json_out(capsys)
    assert set(load_model(model).drive.manipulator) <= set(res["channels"]), sorted(res)
    assert main(["identify", "s.csv", *m, "--json", "--report", "rep"]) == 0
    ident = _json_out(capsys)
    assert ident["outcome"] == "no_significant_effect", ident
    assert (d / "rep" / "report.html").is_file()

    # a ROS 2 bag out and back, read with no map; identify the bag
    assert main(["bag", "export", "s.csv", *m, "--out", "bag"]) == 0
    assert main(["bag", "info", "bag"]) == 0
    assert main(["bag", "import", "bag", *m, "--out", "back.csv"]) == 0
    a = np.genfromtxt(d / "s.csv", delimiter=",", names=True)
    b = np.genfromtxt(d / "back.csv", delimiter=",", names=True)
    q = [n for n in a.dtype.names if n.startswith("q_")]
    assert len(q) == 10 and all(n in b.dtype.names for n in q)
    capsys.readouterr()
    assert main(["identify", "bag", *m, "--json"]) == 0
    assert _json_out(capsys)["outcome"] == "no_significant_effect"

    # the NMPC on the machine's own task; a fleet of two logs; a small sweep
    capsys.readouterr()
    assert main(["mpc", *m, "--duration", "1", "--json", "--out", "mpc"]) == 0     # (demo ran the whole task)
    s = _json_out(capsys)
    assert s["violations"] == 0 and list((d / "mpc").glob("husky_ur5*")), s
    assert main(["identify", "s.csv", "back.csv", *m, "--workers", "1", "--out", "fleet"]) == 0   # two logs on Dask
    assert list((d / "fleet").iterdir())
    assert main(["sweep", "straight", *m, "--param", "mu=0.5:0.8:2", "--duration", "1", "--workers", "1",
                 "--out", "sweep"]) == 0
    assert list((d / "sweep").iterdir())
