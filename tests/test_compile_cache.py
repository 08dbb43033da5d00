"""The numba cache is discarded exactly when a source of the package changes."""

from apf_highway.compile_cache import STAMP_NAME, discard_if_stale, sources_digest


def _package(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 2\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    for name in ("a.f-3.py311.nbi", "a.f-3.py311.1.nbc", "a.cpython-311.pyc"):
        (cache / name).write_bytes(b"old")
    return cache


def test_stale_cache_is_discarded_once_and_fresh_files_are_kept(tmp_path):
    cache = _package(tmp_path)
    assert discard_if_stale(tmp_path)  # no stamp yet: the cache may be stale
    assert sorted(p.name for p in cache.iterdir()) == ["a.cpython-311.pyc", STAMP_NAME]
    assert (cache / STAMP_NAME).read_text() == sources_digest(tmp_path)
    (cache / "b.g-1.py311.nbi").write_bytes(b"new")  # compiled against these sources
    assert not discard_if_stale(tmp_path)
    assert (cache / "b.g-1.py311.nbi").exists()


def test_an_edit_in_any_module_discards_every_module_s_cache(tmp_path):
    cache = _package(tmp_path)
    discard_if_stale(tmp_path)
    (cache / "a.f-3.py311.nbi").write_bytes(b"new")
    (tmp_path / "b.py").write_text("y = 3\n")  # a's compiled code may have inlined b's
    assert discard_if_stale(tmp_path)
    assert not (cache / "a.f-3.py311.nbi").exists()


def test_digest_sees_names_and_contents(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    first = sources_digest(tmp_path)
    (tmp_path / "a.py").rename(tmp_path / "c.py")
    assert sources_digest(tmp_path) != first
