"""The content-keyed stage cache: keys, atomic entries, validation, listing, cleaning."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.cache import (Cache, code_hash, module_source_hash, read_tree, stage_key,
                            write_tree)


def test_tree_round_trip(tmp_path):
    tree = {"a": np.arange(5.0), "b": {"c": np.array([1, 2], dtype=np.int8), "d": "text",
                                        "e": [1, 2.5, None], "f": float("nan")},
            "names": np.array(["TT", "TB"], dtype=object), "flag": True, "n": 3}
    write_tree(tmp_path / "t.h5", tree)
    back = read_tree(tmp_path / "t.h5")
    assert np.array_equal(back["a"], tree["a"])
    assert back["b"]["c"].dtype == np.int8 and np.array_equal(back["b"]["c"], [1, 2])
    assert back["b"]["d"] == "text" and back["b"]["e"] == [1, 2.5, None]
    assert np.isnan(back["b"]["f"])
    assert list(back["names"]) == ["TT", "TB"]
    assert back["flag"] is True and back["n"] == 3


def test_key_depends_on_everything_it_names():
    base = stage_key("sweep", {"x": 1.0}, {"potentials": "abc"}, "code1", version="1.0")
    assert base == stage_key("sweep", {"x": 1.0}, {"potentials": "abc"}, "code1", version="1.0")
    assert base != stage_key("sweep", {"x": 1.0000001}, {"potentials": "abc"}, "code1", version="1.0")
    assert base != stage_key("sweep", {"x": 1.0}, {"potentials": "abd"}, "code1", version="1.0")
    assert base != stage_key("sweep", {"x": 1.0}, {"potentials": "abc"}, "code2", version="1.0")
    assert base != stage_key("sweep", {"x": 1.0}, {"potentials": "abc"}, "code1", version="1.1")
    assert base != stage_key("trajectory", {"x": 1.0}, {"potentials": "abc"}, "code1", version="1.0")


def test_code_hash_follows_the_source(tmp_path, monkeypatch):
    mod = tmp_path / "rbcshear_probe_module.py"
    mod.write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    first = code_hash(["rbcshear_probe_module", "pipeline.cache"])
    assert first == code_hash(["pipeline.cache", "rbcshear_probe_module"])  # order-free
    mod.write_text("X = 2  # changed\n")
    assert code_hash(["rbcshear_probe_module", "pipeline.cache"]) != first


def test_absent_module_hashes_as_absent():
    assert module_source_hash("pipeline.no_such_module_here") == "absent:pipeline.no_such_module_here"


def test_store_lookup_and_validation(tmp_path):
    cache = Cache(tmp_path)
    extra = tmp_path / "fig.png"
    extra.write_bytes(b"\x89PNG fake")
    entry = cache.store("k1", {"stage": "sweep", "scene": "s"}, {"v": np.ones(3)}, {"fig.png": extra})
    assert cache.check("k1") == ("hit", "")
    assert np.array_equal(cache.lookup("k1").tree()["v"], np.ones(3))
    assert entry.meta["files"]["fig.png"]["size"] == extra.stat().st_size
    # a flipped byte fails the checksum: reported, removed, not trusted
    f = cache.entry_path("k1") / "fig.png"
    data = bytearray(f.read_bytes())
    data[0] ^= 0xFF
    f.write_bytes(bytes(data))
    state, why = cache.check("k1")
    assert state == "invalid" and "checksum" in why
    assert cache.lookup("k1") is None
    assert cache.check("k1") == ("miss", "")


def test_truncated_and_unreadable_entries_are_invalid(tmp_path):
    cache = Cache(tmp_path)
    cache.store("k2", {"stage": "a"}, {"v": np.arange(100.0)})
    r = cache.entry_path("k2") / "result.h5"
    r.write_bytes(r.read_bytes()[:50])
    assert cache.check("k2")[0] == "invalid"
    cache.store("k3", {"stage": "a"}, {"v": 1})
    (cache.entry_path("k3") / "meta.json").write_text("{not json")
    assert cache.check("k3")[0] == "invalid"


def test_failed_store_leaves_nothing(tmp_path):
    cache = Cache(tmp_path)
    with pytest.raises(ValueError):
        cache.store("k4", {"stage": "a"}, {"bad/key": 1})
    assert cache.check("k4") == ("miss", "")
    assert not list((tmp_path / "tmp").iterdir())


def test_list_and_clean(tmp_path):
    cache = Cache(tmp_path)
    cache.store("a" * 64, {"stage": "sweep", "scene": "s1"}, {"v": np.zeros(10)})
    cache.store("b" * 64, {"stage": "outputs", "scene": "s1"}, {"v": 1})
    entries = cache.entries()
    assert {e["stage"] for e in entries} == {"sweep", "outputs"}
    assert all(e["size"] > 0 and e["created"] and e["valid"] for e in entries)
    assert cache.clean(stage="sweep")["removed"] == 1
    assert [e["stage"] for e in cache.entries()] == ["outputs"]
    assert cache.clean()["removed"] == 1
    assert cache.entries() == []


def test_cache_commands(tmp_path, monkeypatch, capsys):
    from pipeline.cli import main
    monkeypatch.setenv("RBCSHEAR_CACHE", str(tmp_path))
    Cache().store("c" * 64, {"stage": "sweep", "scene": "demo"}, {"v": np.zeros(3)})
    assert main(["cache", "list", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["root"] == str(tmp_path)
    assert [e["stage"] for e in out["entries"]] == ["sweep"]
    assert main(["cache", "list"]) == 0
    assert "sweep" in capsys.readouterr().out
    assert main(["cache", "clean", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["removed"] == 1
    assert Cache().entries() == []


def test_default_location(tmp_path, monkeypatch):
    monkeypatch.delenv("RBCSHEAR_CACHE", raising=False)
    monkeypatch.chdir(tmp_path)
    assert Cache().root == tmp_path / ".rbcshear-cache"
    monkeypatch.setenv("RBCSHEAR_CACHE", str(tmp_path / "elsewhere"))
    assert Cache().root == tmp_path / "elsewhere"
