"""The on-disk caches of compiled libraries stay bounded on every platform: ``bound_cache``
removes the least recently modified libraries of the suffix the caches write on this
platform (.so, .dylib on macOS, .dll on Windows; ``native.cache.library_suffix``), never
the one just built (``keep``)."""

from __future__ import annotations

import os
import shutil
import sys

import pytest

from redyn.export.fmu.package import _platform
from redyn.native import cache

PLATFORMS = [("linux", ".so"), ("darwin", ".dylib"), ("win32", ".dll")]


def _library(folder, name: str, size: int, age: int):
    """A file of ``size`` bytes last modified ``age`` hours ago."""
    path = folder / name
    path.write_bytes(b"\0" * size)
    when = 1.7e9 - 3600 * age
    os.utime(path, (when, when))
    return path


@pytest.mark.parametrize("platform, suffix", PLATFORMS)
def test_the_oldest_libraries_of_this_platforms_suffix_go_first_never_keep(
        tmp_path, monkeypatch, platform, suffix):
    monkeypatch.setattr(sys, "platform", platform)
    assert cache.library_suffix() == suffix
    keep = _library(tmp_path, f"keep{suffix}", 1000, age=9)     # the oldest of all
    old = [_library(tmp_path, f"old{k}{suffix}", 1000, age=8 - k) for k in range(3)]
    new = [_library(tmp_path, f"new{k}{suffix}", 1000, age=2 - k) for k in range(2)]
    other = _library(tmp_path, "source.c", 10_000, age=20)      # not a library: left
    cache.bound_cache(tmp_path, keep=keep, limit=3500)
    assert keep.exists() and other.exists() and all(p.exists() for p in new)
    assert not any(p.exists() for p in old)                     # 6000 B -> 3000 B
    cache.bound_cache(tmp_path, keep=keep, limit=0)             # all out, keep stays
    assert keep.exists() and not any(p.exists() for p in new)


@pytest.mark.parametrize("platform, suffix", PLATFORMS)
def test_both_caches_name_their_libraries_by_that_suffix(monkeypatch, platform, suffix):
    monkeypatch.setattr(sys, "platform", platform)
    assert cache._cached("redyn_x", "key", "cc").suffix == suffix      # $REDYN_CACHE
    assert _platform(2)[1] == _platform(3)[1] == suffix                # $REDYN_CACHE/fmu


@pytest.mark.skipif(cache.compiler() is None or shutil.which(cache.compiler()) is None,
                    reason="no C compiler")
def test_a_build_on_macos_bounds_its_cache(tmp_path, monkeypatch):
    """shared_library names its library .dylib on macOS (gcc writes any name) and then
    bounds the folder: the old .dylib files past CACHE_BYTES are removed."""
    monkeypatch.setenv("REDYN_CACHE", str(tmp_path))
    monkeypatch.setattr(sys, "platform", "darwin")
    old = [_library(tmp_path, f"redyn_old{k}_0123.dylib", 100_000, age=5 - k) for k in range(3)]
    monkeypatch.setattr(cache, "CACHE_BYTES", 250_000)
    lib = cache.shared_library("redyn_bound_test", "bound test",
                               lambda: "double redyn_one(void) { return 1.0; }\n")
    assert lib is not None and lib.suffix == ".dylib" and lib.exists()
    assert lib.stat().st_size < 50_000                         # 315 kB -> 215 kB
    assert [p.exists() for p in old] == [False, True, True]     # the oldest one out
