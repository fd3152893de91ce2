"""Measured logs (ssmm/data/logs.py): the format is read as documented, and every
bad file is refused with a one-line error naming the column or line — by the CLI
with exit status 2 and the model file untouched."""
from __future__ import annotations

import hashlib
import json
import shutil

import numpy as np
import pytest

from derive.model import DEFAULT_MODEL
from ssmm.cli import main
from ssmm.data.logs import COLUMNS, STATE_COLUMNS, LogError, read_log, write_log
from ssmm.data.log_format import sidecar_name


def synthetic(n=400, dt=0.01, seed=0):
    """A small log that is valid but not physical (format tests only)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    q = np.zeros((n, 12))
    q[:, 2] = 0.65
    q[:, 3] = 1.0
    q[:, 7:] = rng.normal(size=(n, 5)) * 0.01
    v = rng.normal(size=(n, 11)) * 0.01
    tau = rng.normal(size=(n, 5)) * 10
    acc = np.tile([0.0, 0.0, 9.81], (n, 1))
    return t, q, v, tau, acc


@pytest.fixture
def good(tmp_path):
    return write_log(tmp_path / "run.csv", *synthetic())


def edit(path, fn):
    lines = path.read_text().splitlines()
    lines = fn(lines)
    path.write_text("\n".join(lines) + "\n")
    return path


def test_reads_the_documented_format(good):
    log = read_log(good)
    assert log.n == 400 and log.q.shape == (400, 12) and log.v.shape == (400, 11)
    assert log.tau.shape == (400, 5) and log.acc.shape == (400, 3)
    header = good.read_text().splitlines()[0].split(",")
    assert header == COLUMNS


def test_imu_columns_optional_extra_columns_noted_sidecar(tmp_path):
    t, q, v, tau, acc = synthetic()
    p = write_log(tmp_path / "noimu.csv", t, q, v, tau, None, extra={"temperature": t * 0 + 20},
                  meta={"payload": 120.0, "notes": "test", "colour": "yellow"})
    log = read_log(p)
    assert log.acc is None
    assert log.meta["payload"] == 120.0
    assert any("temperature" in n for n in log.notices)
    assert any("colour" in n for n in log.notices)


BAD = [
    # (id, edit of the lines, text the one-line message must contain)
    ("missing_column", lambda L: [",".join(c for c in L[0].split(",") if c != "dq_arm")]
     + [",".join(x for i, x in enumerate(r.split(",")) if i != STATE_COLUMNS.index("dq_arm")) for r in L[1:]],
     "missing column 'dq_arm'"),
    ("misspelt_column", lambda L: [L[0].replace("tau_arm", "tau_amr")] + L[1:],
     "missing column 'tau_arm' (did you mean 'tau_amr'?)"),
    ("nan", lambda L: L[:10] + [L[10].replace(L[10].split(",")[5], "nan", 1)] + L[11:], "line 11"),
    ("inf", lambda L: L[:20] + [",".join(r if i != 12 else "inf" for i, r in enumerate(L[20].split(",")))] + L[21:],
     "column 'vy'"),
    ("text", lambda L: L[:7] + [",".join(r if i != 1 else "abc" for i, r in enumerate(L[7].split(",")))] + L[8:],
     "line 8, column 'x'"),
    ("time_not_increasing", lambda L: L[:30] + [L[29]] + L[31:], "line 31, column 't'"),
    ("too_few_samples", lambda L: L[:20], "too few samples"),
    ("quaternion_not_unit", lambda L: L[:5] + [",".join(r if i != 4 else "1.5" for i, r in enumerate(L[5].split(",")))]
     + L[6:], "line 6, columns 'qw'..'qz': quaternion norm"),
    ("ragged_row", lambda L: L[:9] + [L[9] + ",1.0"] + L[10:], "line 10"),
    ("partial_imu", lambda L: [",".join(c for c in L[0].split(",") if c != "acc_z")]
     + [",".join(r.split(",")[:-1]) for r in L[1:]], "missing column 'acc_z'"),
    ("empty", lambda L: [], "empty file"),
]


@pytest.mark.parametrize("case,fn,needle", BAD, ids=[b[0] for b in BAD])
def test_bad_logs_are_refused_with_one_line(good, case, fn, needle):
    edit(good, fn)
    with pytest.raises(LogError) as e:
        read_log(good)
    msg = str(e.value)
    assert "\n" not in msg and needle in msg, msg


def _model_copy(tmp_path):
    m = tmp_path / "model.toml"
    shutil.copyfile(DEFAULT_MODEL, m)
    return m, hashlib.sha256(m.read_bytes()).hexdigest()


@pytest.mark.parametrize("case,fn,needle", [BAD[1], BAD[2], BAD[5], BAD[7]], ids=["misspelt", "nan", "time", "quat"])
def test_cli_bad_input_exit_2_model_untouched(good, tmp_path, capsys, case, fn, needle):
    edit(good, fn)
    model, digest = _model_copy(tmp_path)
    for cmd in (["identify", str(good), "--apply"], ["residual", str(good)]):
        assert main(cmd + ["--model", str(model)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and needle in err, err
    assert hashlib.sha256(model.read_bytes()).hexdigest() == digest
    assert not (tmp_path / "generated").exists()


def test_log_shorter_than_the_held_out_window(tmp_path, capsys):
    p = write_log(tmp_path / "short.csv", *synthetic(n=600))       # 6 s
    model, digest = _model_copy(tmp_path)
    assert main(["identify", str(p), "--model", str(model), "--apply", "--holdout", "5"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "held-out window" in err and "column 't'" in err, err
    assert hashlib.sha256(model.read_bytes()).hexdigest() == digest


def test_bad_sidecar(good, capsys):
    sidecar_name(good).write_text("{not json")
    with pytest.raises(LogError, match="not valid JSON"):
        read_log(good)
    for payload in (-3, 1e308):
        sidecar_name(good).write_text(json.dumps({"payload": payload}))
        with pytest.raises(LogError, match="payload"):
            read_log(good)


@pytest.mark.parametrize("name", ["{stem}.json", "{stem}.csv.json"])
@pytest.mark.parametrize("text, why", [("", "empty"), ("{not json", "not valid JSON"), ("[1, 2]", "not a JSON object"),
                                       ('{"outcome": "no_significant_effect"}', "none of the sidecar's keys")])
def test_a_file_of_an_old_sidecar_name_that_holds_no_metadata_is_ignored_with_a_notice(good, name, text, why):
    """``ssmm identify LOG.csv --json > LOG.json`` empties LOG.json before the run: the old
    names are still read, but what is not metadata there is someone else's file."""
    side = good.with_name(name.format(stem=good.stem))
    side.write_text(text)
    log = read_log(good)
    assert log.meta == {} and any(side.name in n and why in n and "ignored" in n for n in log.notices), log.notices
    side.write_text(json.dumps({"payload": 120.0}))              # an old sidecar with metadata: read
    assert read_log(good).meta == {"payload": 120.0}
    sidecar_name(good).write_text(json.dumps({"payload": 7.0}))  # the current name first
    assert read_log(good).meta == {"payload": 7.0}


def test_bad_options_exit_2(good, capsys):
    assert main(["identify", str(good), "--holdout", "-1"]) == 2
    assert "--holdout" in capsys.readouterr().err
