"""A long generated C function cut into translation units (native/split.py) computes the
very same doubles, and ``external`` compiles a long entry in pieces."""

import subprocess

import casadi as ca
import numpy as np
import pytest

from redyn.native import cache, split
from redyn.native.cache import c_source, compiler

pytestmark = pytest.mark.skipif(compiler() is None, reason="needs a C compiler")


def _long_function(name: str, n: int = 6, rounds: int = 40) -> ca.Function:
    """Straight-line code of ~50 statements a round, with a lookup table's call, a sqrt
    (NaN below 0) and values that stay live across the whole function."""
    x, p = ca.SX.sym("x", n), ca.SX.sym("p", 2)
    table = ca.interpolant("table", "linear", [[0.0, 0.5, 1.0, 2.0]], [0.0, 1.0, -1.0, 3.0])
    early = [ca.sin(x[i]) * p[0] for i in range(n)]          # used again at the end
    y = x
    for k in range(rounds):
        y = ca.vertcat(*[ca.cos(y[i] * p[1]) + y[(i + 1) % n] / (1 + y[(i + k) % n] ** 2)
                         for i in range(n)])
        if k % 20 == 0:
            y[0] = y[0] + table(y[1])
    out = ca.vertcat(y + ca.vertcat(*early), ca.sqrt(x[0]) * y[2])
    return ca.Function(name, [x, p], [out, out[:3] * out[3]])


def _compile(texts, folder, opt="-O1"):
    objects = []
    for i, text in enumerate(texts):
        c, o = folder / f"u{i}.c", folder / f"u{i}.o"
        c.write_text(text)
        subprocess.run([compiler(), opt, "-fPIC", "-fno-math-errno", "-c", str(c), "-o", str(o)],
                       check=True)
        objects.append(str(o))
    lib = folder / "lib.so"
    subprocess.run([compiler(), "-shared", *objects, "-o", str(lib), "-lm"], check=True)
    return lib


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    f = _long_function("long_f")
    text = c_source([f], "redyn_long_f_0")
    texts = split.split_source(text, 3, "redyn_long_f_0")
    root = tmp_path_factory.mktemp("split")
    (root / "whole").mkdir(), (root / "cut").mkdir()
    whole = ca.external("long_f", str(_compile([text], root / "whole")))
    cut = ca.external("long_f", str(_compile(texts, root / "cut")))
    return f, whole, cut, texts


def test_split_is_bit_identical_to_the_whole_function(pair):
    f, whole, cut, texts = pair
    assert len(texts) == 4                                  # main + 3 pieces
    assert all("_part" in t for t in texts[1:])
    rng = np.random.default_rng(7)
    for k in range(40):
        x = rng.uniform(-1.5, 2.5, 6)
        if k % 10 == 0:
            x[0] = -0.3                                     # sqrt of a negative: NaN
        p = rng.uniform(0.2, 1.5, 2)
        for a, b, ref in zip(cut(x, p), whole(x, p), f(x, p)):
            a, b = np.array(a), np.array(b)
            assert np.array_equal(a, b, equal_nan=True)     # bit for bit, NaN where NaN
            np.testing.assert_allclose(a, np.array(ref), rtol=1e-12, atol=1e-12)
        assert np.isnan(np.array(cut(x, p)[0])[-1]) == (x[0] < 0)


def test_split_leaves_other_code_alone():
    text = "int f(void) { return 0; }\n"
    assert split.split_source(text, 4, "x") == [text]
    x = ca.SX.sym("x")
    small = c_source([ca.Function("small", [x], [x ** 2])], "redyn_small_0")
    assert split.pieces_for(small) == 1
    assert split.split_source(small, 1, "redyn_small_0") == [small]


def test_external_compiles_a_long_entry_in_pieces(tmp_path, monkeypatch):
    monkeypatch.setenv("REDYN_CACHE", str(tmp_path))
    monkeypatch.setattr(split, "MIN_STATEMENTS", 100)
    monkeypatch.setattr(split, "STATEMENTS_PER_PIECE", 400)
    seen = []
    real = cache.shared_library_parts

    def spy(name, key_text, parts):
        def listed():
            out = parts()
            seen.extend(opt for _, opt in out)
            return out
        return real(name, key_text, listed)

    monkeypatch.setattr(cache, "shared_library_parts", spy)
    f = _long_function("long_g")
    g = cache.compiled(f, derivatives=False)
    assert len(seen) >= 4 and set(seen) == {cache.SPLIT_OPTIMIZATION}    # main + pieces
    x, p = np.linspace(0.1, 1.2, 6), np.array([0.7, 1.1])
    for a, b in zip(g(x, p), f(x, p)):
        np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-13, atol=1e-13)
