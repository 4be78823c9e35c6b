"""The compiled kernel gives the same bits whether a process compiles it or loads it from
numba's cache (the standard: same inputs and seed, same bits out). A study's first jobs
compile, the rest load. Before the force evaluation was inlined into the time-step loop the
two differed: on the bench's model, members 1-8 of a batch of ten by up to 2.7e-13 of the
maximum, members 9-10 and a single member not; this test failed there (checked). The
single-precision sine products (the GA methods' default) are a kernel of their own types and
are checked the same way.

A process's first call of a kernel waits for the compile lock (cmdea.jitcache), so that two
processes never write the cache at once, unless the cache holds that call's code completely
(an entry saved since the kernel's index last changed): then it only loads, and does not wait
for another process's compile."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import time

import numpy as np

from tests.conftest import SHORT_TRACK

_PASS = f"""
import sys
import numpy as np
from threadpoolctl import threadpool_limits
threadpool_limits(1)
from cmdea.config import load_config, model_parameters
from cmdea.irregularity import sample_profile
from cmdea.model import CoupledModel
params = model_parameters(load_config(overrides={SHORT_TRACK!r}))
x, z = sample_profile("china", params.geometry.length, params.irregularity_spacing,
                      np.random.default_rng(0))
model = CoupledModel(params, 300.0, x, z)
rng = np.random.default_rng(5)
damage = np.zeros((10, model.geometry.n_units))
for row in damage:
    row[rng.integers(0, row.size, 4)] = rng.random(4)
start = model.static_state(damage)
def single():
    return model.simulate(damage, start, precision="single").wheel_acceleration
if sys.argv[2] == "single":
    np.save(sys.argv[1], single())
else:  # in this order: the single-precision loop is compiled, and saved, last
    np.save(sys.argv[1], np.vstack([model.simulate(damage[:1]).wheel_acceleration[:, 1:],
                                    model.simulate(damage, start).wheel_acceleration,
                                    single()]))
"""


def _cache_files(cache) -> dict:
    return {p: p.stat().st_mtime_ns for p in cache.rglob("*") if p.suffix in (".nbi", ".nbc")}


def _lock_path(env) -> str:
    return subprocess.run(
        [sys.executable, "-c", "from cmdea import integration, jitcache; "
         "print(jitcache.lock_path(integration.zhai_run))"],
        env=env, check=True, capture_output=True, text=True).stdout.strip()


def test_a_cached_kernel_gives_the_bits_of_a_fresh_compile(tmp_path):
    cache = tmp_path / "numba_cache"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "OPENBLAS_NUM_THREADS": "1"}
    outputs, loaded_s = [], 0.0
    for run in ("compiled", "loaded", "waited"):
        out = tmp_path / f"{run}.npy"
        command = [sys.executable, "-c", _PASS, str(out), "all"]
        if run == "waited":
            # Another process holds the compile lock: this one must not start its kernels
            # (with the cache warm, unblocked, it would be done in a few seconds) until the
            # lock is released.
            lock = _lock_path(env)
            with open(lock, "a") as held:
                fcntl.flock(held, fcntl.LOCK_EX)
                job = subprocess.Popen(command, env=env, stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE)
                time.sleep(max(12.0, 3 * loaded_s))
                assert job.poll() is None, "the kernels ran while the compile lock was held"
                assert not out.exists()
            _, err = job.communicate(timeout=120)
            assert job.returncode == 0, err.decode()
        else:
            begun = time.perf_counter()
            subprocess.run(command, env=env, check=True, capture_output=True)
            loaded_s = time.perf_counter() - begun
        outputs.append(np.load(out))
        if run == "compiled":
            written = _cache_files(cache)
            assert written, "the first process wrote no cache"
    assert _cache_files(cache) == written, "a later process compiled instead of loading"
    assert np.array_equal(outputs[0], outputs[1])
    assert np.array_equal(outputs[0], outputs[2])

    # The double-precision entry of the time-step loop was saved before the single one
    # rewrote the index, so it went through the lock above; the single-precision loop (saved
    # last) and the force evaluation (one entry) are in the cache completely: a process that
    # needs only those runs while the lock is held.
    out = tmp_path / "bypassed.npy"
    with open(_lock_path(env), "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        job = subprocess.run([sys.executable, "-c", _PASS, str(out), "single"], env=env,
                             capture_output=True, timeout=120)
        assert job.returncode == 0, job.stderr.decode()
    assert np.array_equal(np.load(out), outputs[0][-10:])
    assert _cache_files(cache) == written


def test_a_plain_function_is_called_without_a_lock():
    """Under NUMBA_DISABLE_JIT the kernels are plain Python functions: no cache, no lock."""
    from cmdea import jitcache

    assert jitcache.call(lambda a, b: a + b, 1, 2) == 3
    assert jitcache._depth == 0


_PRODUCT = """
import numpy as np
from cmdea import tiled
a, x, c = np.ones((3, 4)), np.ones((4, 9)), np.zeros((3, 9))
tiled.matmul_rows(a, x, c)
assert np.all(c == 4.0)
print(sum(tiled.matmul_rows.stats.cache_hits.values()))
"""


def test_an_edit_of_any_kernel_source_recompiles_the_cached_kernel(tmp_path):
    """numba keys a cached function on its own file only; the kernel's code also holds the
    tiled products and vehicle.py's constants. Here a cached function of tiled.py must be
    compiled afresh after an edit of vehicle.py (with numba's own key it was loaded: checked),
    and still be loaded after an edit of a module the kernel does not depend on."""
    import shutil

    import cmdea

    package = tmp_path / "src" / "cmdea"
    shutil.copytree(os.path.dirname(cmdea.__file__), package,
                    ignore=shutil.ignore_patterns("__pycache__"))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
           "PYTHONPATH": str(tmp_path / "src"), "OPENBLAS_NUM_THREADS": "1"}

    def hits() -> int:
        run = subprocess.run([sys.executable, "-c", _PRODUCT], env=env, cwd=tmp_path,
                             check=True, capture_output=True, text=True)
        return int(run.stdout.split()[-1])

    def edit(name: str) -> None:
        with open(package / name, "a") as source:
            source.write("# edited\n")

    assert hits() == 0  # compiled and saved
    assert hits() == 1  # loaded
    edit("model.py")  # not a kernel source
    assert hits() == 1
    edit("vehicle.py")
    assert hits() == 0  # compiled afresh
    assert hits() == 1
