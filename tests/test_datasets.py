"""DaISy reader and downloader (robustid.data.datasets); no network: urlopen is monkeypatched."""

from __future__ import annotations

import gzip
import hashlib
import io
from pathlib import Path
from urllib.error import URLError

import numpy as np
import pytest
from _daisy import DAISY, has_record

import robustid
from robustid import datasets
from robustid.data.datasets import RECORDS, DaisyRecord, fetch_daisy, get_data_home, load_daisy

needs_shared = pytest.mark.skipif(not has_record("dryer"), reason=f"no DaISy data at {DAISY}")


def _write(path: Path, rows) -> Path:
    path.write_text("".join("   ".join(f"{v:.7e}" for v in row) + "\t\n" for row in rows))
    return path


def test_parse_synthetic_two_and_three_columns(tmp_path):
    rows = np.column_stack([np.arange(5.0), np.arange(5.0) ** 2])
    rec = load_daisy(_write(tmp_path / "toy.dat", rows))
    np.testing.assert_allclose(rec.u, rows[:, 0])
    np.testing.assert_allclose(rec.y, rows[:, 1])
    assert rec.dt == 1.0 and rec.name == "toy" and rec.time is None and rec.delay is None
    three = np.column_stack([0.5 * np.arange(6), np.ones(6), np.arange(6.0)])
    path = _write(tmp_path / "three.dat", three)
    with pytest.raises(ValueError, match="has 3 columns: pass columns="):
        load_daisy(path)
    rec = load_daisy(path, columns={"time": 0, "u": 1, "y": 2})
    assert rec.dt == 0.5 and rec.u.shape == (6,)
    np.testing.assert_allclose(rec.time, three[:, 0])
    # several inputs / outputs, a given dt
    rec = load_daisy(path, columns={"u": [0, 1], "y": 2}, dt=0.1)
    assert rec.u.shape == (6, 2) and rec.dt == 0.1
    assert rec.to_frame().columns.tolist() == ["u1", "u2", "y"]
    assert "inputs=2" in repr(rec)


def test_parse_gzip_comments_and_errors(tmp_path):
    text = "% a comment\n1.0 2.0\n\n3.0 4.0  # trailing\n"
    gz = tmp_path / "c.dat.gz"
    gz.write_bytes(gzip.compress(text.encode()))
    rec = load_daisy(gz)
    np.testing.assert_allclose(rec.y, [2.0, 4.0])
    assert rec.name == "c"
    (tmp_path / "ragged.dat").write_text("1 2\n3 4 5\n")
    with pytest.raises(ValueError, match="line 2: 3 columns"):
        load_daisy(tmp_path / "ragged.dat")
    (tmp_path / "text.dat").write_text("1 2\nfoo bar\n")
    with pytest.raises(ValueError, match="line 2: not a row of numbers"):
        load_daisy(tmp_path / "text.dat")
    (tmp_path / "empty.dat").write_text("\n")
    with pytest.raises(ValueError, match="no data"):
        load_daisy(tmp_path / "empty.dat")
    with pytest.raises(FileNotFoundError, match="not a known record"):
        load_daisy(tmp_path / "missing.dat")
    with pytest.raises(TypeError, match="columns must be a dict"):
        load_daisy(tmp_path / "c.dat.gz", columns=[0, 1])
    with pytest.raises(ValueError, match="column indices"):
        load_daisy(tmp_path / "c.dat.gz", columns={"u": 0, "y": 5})
    with pytest.raises(TypeError, match="path_or_name"):
        load_daisy(3)


def test_known_record_not_cached_says_how_to_get_it(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"fetch_daisy\('dryer'\)"):
        load_daisy("dryer", data_home=tmp_path)


def test_data_home_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBUSTID_DATA", str(tmp_path / "env"))
    assert get_data_home() == tmp_path / "env"
    assert get_data_home(tmp_path / "arg") == tmp_path / "arg"
    monkeypatch.delenv("ROBUSTID_DATA")
    assert get_data_home() == Path.home() / "robustid_data"


class _Response(io.BytesIO):
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_fetch_daisy_downloads_decompresses_and_caches(tmp_path, monkeypatch):
    content = b"6.41 4.7660989\n3.41 4.7636589\n"
    calls = []

    def fake_urlopen(url, timeout):
        calls.append(url)
        return _Response(gzip.compress(content))

    monkeypatch.setattr(datasets, "urlopen", fake_urlopen)
    monkeypatch.setitem(
        RECORDS,
        "dryer",
        RECORDS["dryer"].__class__(
            **{**RECORDS["dryer"].__dict__, "md5": hashlib.md5(content).hexdigest()}
        ),
    )
    path = fetch_daisy("dryer", data_home=tmp_path)
    assert calls == ["https://ftp.esat.kuleuven.be/pub/SISTA/data/mechanical/dryer.dat.gz"]
    assert path == tmp_path / "dryer.dat" and path.read_bytes() == content
    fetch_daisy("dryer", data_home=tmp_path)  # cached: no second download
    assert len(calls) == 1
    rec = load_daisy("dryer", data_home=tmp_path)
    assert rec.dt == 0.08 and rec.delay == 3 and rec.daisy_id == "96-006"
    np.testing.assert_allclose(rec.u, [6.41, 3.41])
    # force downloads again; a differing MD5 only warns
    monkeypatch.setitem(RECORDS, "heating_system", RECORDS["heating_system"])
    with pytest.warns(UserWarning, match="MD5 differs"):
        fetch_daisy("heating_system", data_home=tmp_path, force=True)
    assert calls[-1].endswith("/thermic/heating_system.dat.gz")


def test_load_daisy_download_flag(tmp_path, monkeypatch):
    monkeypatch.setattr(
        datasets, "urlopen", lambda url, timeout: _Response(b"0 9 129.3\n2 9 129.5\n")
    )
    with pytest.warns(UserWarning, match="MD5"):
        rec = load_daisy("heating_system", data_home=tmp_path, download=True)
    assert rec.dt == 2.0 and rec.u.tolist() == [9.0, 9.0]


def test_fetch_daisy_offline_error(tmp_path, monkeypatch):
    def offline(url, timeout):
        raise URLError("no network")

    monkeypatch.setattr(datasets, "urlopen", offline)
    with pytest.raises(ConnectionError, match="offline.*dryer.dat"):
        fetch_daisy("dryer", data_home=tmp_path)
    assert not (tmp_path / "dryer.dat").exists()
    with pytest.raises(ValueError, match="name must be one of"):
        fetch_daisy("nope", data_home=tmp_path)


def test_fetch_daisy_refuses_garbage(tmp_path, monkeypatch):
    monkeypatch.setattr(datasets, "urlopen", lambda url, timeout: _Response(b"<html>404</html>"))
    with pytest.raises(ValueError, match="not a row of numbers"):
        fetch_daisy("dryer", data_home=tmp_path)
    assert not (tmp_path / "dryer.dat").exists()


def test_record_split_and_frame():
    rec = DaisyRecord(np.arange(9.0), np.arange(9.0) * 2, dt=2.0, name="x", time=np.arange(9.0))
    est, val = rec.split()
    assert len(est) == 6 and len(val) == 3 and val.time[0] == 6.0 and est.dt == 2.0
    assert rec.to_frame().columns.tolist() == ["time", "u", "y"]
    with pytest.raises(ValueError, match="fraction"):
        rec.split(1.0)
    with pytest.raises(ValueError, match="same number of samples"):
        DaisyRecord(np.zeros(3), np.zeros(4))


def test_exports():
    assert robustid.load_daisy is load_daisy and robustid.fetch_daisy is fetch_daisy
    assert robustid.data.datasets is datasets


@needs_shared
def test_shared_real_records():
    dryer = load_daisy(DAISY / "dryer.dat")
    assert dryer.u.shape == (1000,) and dryer.y.shape == (1000,)
    assert dryer.dt == 0.08 and dryer.delay == 3 and dryer.name == "dryer"
    assert set(np.unique(dryer.u)) == {3.41, 6.41}
    assert 4.0 < dryer.y.mean() < 6.0
    heat = load_daisy(DAISY / "heating_system.dat")
    assert heat.u.shape == (801,) and heat.y.shape == (801,) and heat.time.shape == (801,)
    assert heat.dt == 2.0 and heat.delay == 2 and heat.time[-1] == 1600.0
    assert 100.0 < heat.y.mean() < 160.0
    for rec in (dryer, heat):
        meta = RECORDS[rec.name]
        assert hashlib.md5(rec.source.read_bytes()).hexdigest() == meta.md5
        assert len(rec) == meta.n_samples


@pytest.mark.parametrize(
    ("name", "u_shape", "y_shape", "delay"),
    [
        ("ballbeam", (1000,), (1000,), 1),
        ("CD_player_arm", (2048, 2), (2048, 2), 1),
        ("thermic_res_wall", (1680, 2), (1680,), 0),
    ],
)
def test_the_other_shared_records_by_name(name, u_shape, y_shape, delay):
    """Read by name from the one data location: the metadata match the files."""
    if not has_record(name):
        pytest.skip(f"no {name} at {DAISY}")
    rec = load_daisy(name, data_home=DAISY)
    meta = RECORDS[name]
    assert rec.u.shape == u_shape and rec.y.shape == y_shape and len(rec) == meta.n_samples
    assert rec.delay == delay and rec.daisy_id == meta.daisy_id
    assert hashlib.md5(rec.source.read_bytes()).hexdigest() == meta.md5
    assert rec.data.shape[1] == np.size(meta.columns["u"]) + np.size(meta.columns["y"])


@needs_shared
def test_shared_records_through_the_cache(tmp_path, monkeypatch):
    """A file URL stands in for the DaISy server."""
    from urllib.request import urlopen

    gz = tmp_path / "dryer.dat.gz"
    gz.write_bytes(gzip.compress((DAISY / "dryer.dat").read_bytes()))
    monkeypatch.setattr(datasets, "urlopen", lambda url, timeout: urlopen(gz.as_uri()))
    path = fetch_daisy("dryer", data_home=tmp_path / "cache")
    assert path.read_bytes() == (DAISY / "dryer.dat").read_bytes()
    assert load_daisy("dryer", data_home=tmp_path / "cache").u.shape == (1000,)
