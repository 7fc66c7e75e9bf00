"""The compiled loops' disk cache: its numba versions, its fallback, the notice, small calls."""

import json
import os
import subprocess
import sys
import textwrap
import time

import pytest

from condyle.kernels import backend, cache

needs_numba = pytest.mark.skipif(not backend.HAVE_NUMBA, reason="numba is not installed")


@pytest.mark.parametrize(("version", "expected"), [
    ("0.57.1", False), ("0.58.0", True), ("0.68.1", True), ("0.69.0rc1", False),
    ("1.0.0", False), ("dev", False)])
def test_the_key_on_the_cache_only_on_tested_numba_versions(version, expected):
    if expected and not backend.HAVE_NUMBA:
        pytest.skip("numba is not installed")
    assert cache.supported(version) is expected


def test_version_tuple():
    assert cache.version_tuple("0.68.1") == (0, 68)
    assert cache.version_tuple("0.69.0rc1") == (0, 69)
    assert cache.version_tuple("nightly") is None


def _run(code, cache_dir, notice="1"):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir), "CONDYLE_COMPILE_NOTICE": notice,
           "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, text=True,
                         capture_output=True, timeout=600, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1]), out.stderr


@needs_numba
@pytest.mark.parametrize("keyed", [True, False])
def test_both_caches_honour_numba_cache_dir_and_are_loaded_again(tmp_path, keyed):
    # keyed=False is the fallback outside the tested versions: numba's own cache.
    (tmp_path / "mod_cached.py").write_text(textwrap.dedent("""
        import numba
        from condyle.kernels import cache

        def twice(x):
            return 2 * x

        loop = cache.install(numba.njit(twice), "stamp-1", KEYED)
    """).replace("KEYED", str(keyed)))
    code = f"""
        import json, sys
        sys.path.insert(0, {str(tmp_path)!r})
        import mod_cached
        had = mod_cached.cache.ready(mod_cached.loop)
        value = mod_cached.loop(21.0)
        print(json.dumps({{"had": had, "value": value,
                          "hits": sum(mod_cached.loop.stats.cache_hits.values()),
                          "kind": type(mod_cached.loop._cache).__name__}}))
    """
    folder = tmp_path / "numba-cache"
    first, _ = _run(code, folder)
    second, _ = _run(code, folder)
    assert first["value"] == second["value"] == 42.0
    assert (first["had"], first["hits"]) == (False, 0)
    assert (second["had"], second["hits"]) == (True, 1)
    assert first["kind"] == ("HashedCache" if keyed else "FunctionCache")
    assert any(folder.rglob("*.nbi"))  # written where NUMBA_CACHE_DIR says


@needs_numba
def test_a_cold_cache_says_so_once_and_small_first_calls_do_not_wait(tmp_path):
    code = """
        import json
        import numpy as np
        import condyle
        from condyle.kernels import chain

        PAPER = condyle.Finger.paper().geometry

        small = chain.fingertip(PAPER, np.zeros((10, 4)))        # numpy: nothing compiles
        one = chain.fingertip(PAPER, np.zeros(4))
        compiled_small = bool(chain._fk_loop.overloads)
        big = chain.fingertip(PAPER, np.zeros((chain.COLD_NUMPY_MAX, 4)))  # compiles
        again = chain.fingertip(PAPER, np.zeros((10, 4)))        # compiled now
        print(json.dumps({"compiled_small": compiled_small, "after": bool(chain._fk_loop.overloads),
                          "same": bool(np.allclose(small, again, atol=1e-12)
                                       and np.allclose(one, big[0], atol=1e-12))}))
    """
    folder = tmp_path / "numba-cache"
    first, err = _run(code, folder)
    assert first == {"compiled_small": False, "after": True, "same": True}
    lines = [line for line in err.splitlines() if "compiling" in line]
    assert len(lines) == 1
    assert lines[0].startswith("condyle: compiling its kernels once (about ")
    assert lines[0].endswith(" s); later runs load them from the cache")
    # warm: loaded, not compiled, so not said; a small call is compiled at once
    second, err = _run(code, folder)
    assert second["compiled_small"] is True
    assert "compiling" not in err
    # and silenced by the environment variable
    _, err = _run(code, tmp_path / "other-cache", notice="0")
    assert "compiling" not in err


@needs_numba
def test_many_small_calls_compile_the_loop_after_the_first_few(tmp_path):
    # A job of many small batches (a finger fit's) is not left on numpy for ever: after
    # COLD_CALLS of them the loop compiles, into the disk cache the next run loads.
    code = """
        import json
        import numpy as np
        import condyle
        from condyle.kernels import backend, chain

        PAPER = condyle.Finger.paper().geometry
        for _ in range(backend.COLD_CALLS):
            chain.fingertip(PAPER, np.zeros((10, 4)))
        before = bool(chain._fk_loop.overloads)
        left = backend.cold_calls_left(chain._fk_loop)
        chain.fingertip(PAPER, np.zeros((10, 4)))
        print(json.dumps({"before": before, "left": left,
                          "after": bool(chain._fk_loop.overloads)}))
    """
    out, _ = _run(code, tmp_path / "numba-cache")
    assert out == {"before": False, "left": 0, "after": True}


@needs_numba
def test_a_small_first_ik_runs_on_numpy_until_its_loop_is_ready(tmp_path):
    from condyle.ik import engine
    from condyle.kernels import ik as kern

    small = engine.COLD_NUMPY_MAX - 1
    loop = kern.first_solve_loop
    expected = backend.ready(loop) or not backend.cold_calls_left(loop)
    assert engine.use_numba("auto", small) is expected
    assert engine.use_numba("auto", engine.COLD_NUMPY_MAX) is True
    assert engine.use_numba("numba", small) is True and engine.use_numba("numpy") is False
    with pytest.raises(Exception, match="`backend` to be one of"):
        engine.use_numba("fast", small)
    code = """
        import json
        import condyle
        from condyle.kernels import ik as kern

        finger = condyle.Finger.paper()
        res = condyle.ik.solve(finger, condyle.trajectories.heart())
        print(json.dumps({"converged": bool(res.converged.all()),
                          "compiled": bool(kern.first_solve_loop.overloads)}))
    """
    out, err = _run(code, tmp_path / "numba-cache")
    assert out == {"converged": True, "compiled": False}
    assert "compiling" not in err


@needs_numba
def test_the_estimate_adds_the_loops_of_its_group_not_yet_compiled(monkeypatch):
    from condyle.kernels import chain, hand_markers

    assert cache.estimate(chain._fk_loop) == cache.COMPILE_SECONDS["chain._fk_loop"]
    loop = hand_markers._solve_loop
    group = next(g for g in cache.GROUPS if "hand_markers._solve_loop" in g)
    loops = {f"{d.py_func.__module__.rsplit('.', 1)[-1]}.{d.py_func.__name__}": d
             for d in backend.ENTRIES}
    expected = sum(cache.COMPILE_SECONDS[n] for n in group
                   if loops[n] is loop or not cache.ready(loops[n]))
    assert cache.estimate(loop) == pytest.approx(expected)
    # a loop of the group whose module is not imported yet counts in full
    monkeypatch.setattr(cache, "GROUPS", ((*group, "elsewhere.loop"),))
    assert cache.estimate(loop) == pytest.approx(expected + cache.DEFAULT_COMPILE_SECONDS)


@needs_numba
def test_a_small_first_hand_fk_runs_on_numpy_until_its_loop_is_ready(tmp_path):
    from condyle.kernels import spatial

    small = spatial.COLD_NUMPY_MAX - 1
    loop = spatial._hand_loop
    expected = backend.ready(loop) or not backend.cold_calls_left(loop)
    assert spatial.hand_tips_compiled(small) is expected
    assert spatial.hand_tips_compiled(spatial.COLD_NUMPY_MAX) is True
    code = """
        import json
        import numpy as np
        from condyle.hand import Hand
        from condyle.kernels import spatial

        hand = Hand.from_anthropometry(190, 85)
        q = np.radians(np.arange(21.0))
        tips = hand.fk(q)
        print(json.dumps({"compiled": bool(spatial._hand_loop.overloads),
                          "tips": bool(np.allclose(tips, hand.landmarks(q)[4::4], atol=1e-12))}))
    """
    out, err = _run(code, tmp_path / "numba-cache")
    assert out == {"compiled": False, "tips": True}
    assert "compiling" not in err


@needs_numba
def test_processes_started_together_on_an_empty_cache_compile_a_loop_once(tmp_path):
    # A process pool's workers on a cold cache: one compiles, the others wait and load.
    (tmp_path / "mod_slow.py").write_text(textwrap.dedent("""
        import time
        import numba
        from condyle.kernels import cache

        def twice(x):
            return 2 * x

        loop = cache.install(numba.njit(twice), "stamp-1", True)
        real = loop._cache.save_overload

        def slow_save(sig, data):  # a compile long enough for the others to find it held
            time.sleep(1.0)
            real(sig, data)

        loop._cache.save_overload = slow_save
    """))
    code = f"""
        import json, sys
        sys.path.insert(0, {str(tmp_path)!r})
        import mod_slow
        value = mod_slow.loop(21.0)
        print(json.dumps({{"value": value,
                          "hits": sum(mod_slow.loop.stats.cache_hits.values()),
                          "misses": sum(mod_slow.loop.stats.cache_misses.values())}}))
    """
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba-cache"),
           "CONDYLE_COMPILE_NOTICE": "0", "PYTHONPATH": os.pathsep.join(sys.path)}
    procs = [subprocess.Popen([sys.executable, "-c", textwrap.dedent(code)], env=env, text=True,
                              stdout=subprocess.PIPE) for _ in range(3)]
    runs = [json.loads(p.communicate(timeout=600)[0].strip().splitlines()[-1]) for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert [r["value"] for r in runs] == [42.0] * 3
    assert sorted(r["misses"] for r in runs) == [0, 0, 1]  # compiled once, loaded twice
    assert sorted(r["hits"] for r in runs) == [0, 1, 1]


def test_a_held_compile_lock_is_waited_for_then_given_up(tmp_path):
    path = str(tmp_path / "deep" / "loop.nbi.lock")
    held = cache.compile_lock(path)
    assert held is not None
    start = time.monotonic()
    assert cache.compile_lock(path, timeout=0.3) is None  # another holder: waited, gave up
    assert time.monotonic() - start >= 0.3
    held.close()
    again = cache.compile_lock(path, timeout=0.0)
    assert again is not None
    again.close()
    (tmp_path / "file").write_text("")
    assert cache.compile_lock(str(tmp_path / "file" / "x.lock")) is None  # no folder: none


@needs_numba
def test_a_compile_that_fails_releases_its_lock(tmp_path, monkeypatch):
    import numba

    monkeypatch.setattr(numba.core.config, "CACHE_DIR", str(tmp_path))
    def bad(x):
        return x + "a"

    loop = cache.install(numba.njit(bad), "stamp-bad", True)
    with pytest.raises(numba.core.errors.TypingError):
        loop(1.0)
    path = loop._cache._cache_file._index_path + ".lock"
    assert path.startswith(str(tmp_path))
    lock = cache.compile_lock(path, timeout=0.0)
    assert lock is not None
    lock.close()
