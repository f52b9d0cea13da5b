"""Checkpoints are data keyed by content (issue 28): a chunk cannot run code, a damaged or
foreign chunk is refused, and a run with any other value is never mixed into a folder."""

import os
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reliability import Joint, monte_carlo
from reliability.checkpoints import CheckpointError
from reliability.fingerprint import fingerprint

LN = {"a": {"distribution": "lognormal", "mean": 2.0, "std": 0.5},
      "b": {"distribution": "normal", "mean": 3.0, "std": 1.0}}
KW = dict(seed=3, levels={"y": [8.0]}, block=1000)


def product(x):
    return {"y": x["a"] * x["b"]}


class Interrupt(Exception):
    pass


class Flaky:
    def __init__(self, fail_after):
        self.fail_after, self.calls = fail_after, 0

    def __fingerprint__(self):          # the same model, whatever its counter
        return "product"

    def __call__(self, x):
        self.calls += 1
        if self.calls > self.fail_after:
            raise Interrupt
        return product(x)


def _stopped_run(folder, joint=None):
    with pytest.raises(Interrupt):
        monte_carlo(Flaky(4), joint or Joint(LN), 10_000, store=folder, **KW)
    chunks = sorted(folder.glob("chunk-*.npz"))
    assert 1 < len(chunks) < 10
    return chunks


class Evil:
    """Unpickling this runs code: it writes a file."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (os.system, (f"touch {self.path}",))


def test_a_pickled_chunk_is_refused_and_runs_nothing(tmp_path):
    store = tmp_path / "ck"
    chunks = _stopped_run(store)
    marker = tmp_path / "pwned"
    chunks[1].write_bytes(pickle.dumps(Evil(marker)))
    with pytest.raises(CheckpointError, match=r"chunk-000001\.npz: cannot be read as data"):
        monte_carlo(Flaky(10**6), Joint(LN), 10_000, store=store, **KW)
    assert not marker.exists()


@pytest.mark.parametrize("damage", ["truncate", "empty", "garbage", "swap", "foreign", "edit"])
def test_a_damaged_or_foreign_chunk_is_refused(tmp_path, damage):
    store = tmp_path / "ck"
    chunks = _stopped_run(store)
    target = chunks[1]
    if damage == "truncate":
        target.write_bytes(target.read_bytes()[: len(target.read_bytes()) // 2])
    elif damage == "empty":
        target.write_bytes(b"")
    elif damage == "garbage":
        target.write_bytes(os.urandom(4096))
    elif damage == "swap":            # chunk 0's file under chunk 1's name
        target.write_bytes(chunks[0].read_bytes())
    elif damage == "foreign":         # a chunk of another run (another seed), in this run's folder
        other = tmp_path / "other"
        with pytest.raises(Interrupt):
            monte_carlo(Flaky(4), Joint(LN), 10_000, store=other, **dict(KW, seed=4))
        target.write_bytes((other / target.name).read_bytes())
    else:                             # an array changed, the digest left as it was
        with np.load(target, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        arrays["mean0"] = arrays["mean0"] * 1.001
        with target.open("wb") as fh:
            np.savez(fh, **arrays)
    with pytest.raises(CheckpointError, match=r"chunk-000001\.npz"):
        monte_carlo(Flaky(10**6), Joint(LN), 10_000, store=store, **KW)


def test_a_changed_correlation_is_another_run(tmp_path):
    """The key held the marginals only: a correlation edited between the stop and the resume mixed
    two studies' chunks. Now the folder is refused as another run's."""
    store = tmp_path / "ck"
    _stopped_run(store, Joint(LN, {("a", "b"): 0.3}))
    with pytest.raises(ValueError, match="holds a run with other settings"):
        monte_carlo(Flaky(10**6), Joint(LN, {("a", "b"): 0.31}), 10_000, store=store, **KW)
    resumed = monte_carlo(Flaky(10**6), Joint(LN, {("a", "b"): 0.3}), 10_000, store=store, **KW)
    assert resumed.to_dict() == monte_carlo(product, Joint(LN, {("a", "b"): 0.3}), 10_000, **KW).to_dict()


def test_a_chunk_round_trips_bit_for_bit(tmp_path):
    from reliability.montecarlo import _decode_chunk, _encode_chunk
    store = tmp_path / "ck"
    full = monte_carlo(product, Joint(LN), 10_000, store=store, **dict(KW, levels={"y": [8.0, 9.0]}))
    res = monte_carlo(Flaky(10**6), Joint(LN), 10_000, **dict(KW, levels={"y": [8.0, 9.0]}))
    assert res.to_dict() == full.to_dict()
    blocks = [(0, 0, {"y": type(next(iter(res.per_replicate[0].values())))(5, 1.5, 2.5, 0.1, 9.0,
                                                                          np.array([3, 1]), None, 2)})]
    hists = {(0, "y"): np.array([0, 4, 0, 1], dtype=np.int64)}
    out_blocks, out_hists = _decode_chunk(_encode_chunk((blocks, hists)))
    a, b = out_blocks[0][2]["y"], blocks[0][2]["y"]
    assert (a.n, a.mean, a.m2, a.lo, a.hi, a.undefined) == (b.n, b.mean, b.m2, b.lo, b.hi, b.undefined)
    assert np.array_equal(a.counts, b.counts) and np.array_equal(out_hists[(0, "y")], hists[(0, "y")])


@pytest.mark.parametrize("hist", [np.array([0, 4, 0, 1]), np.zeros(5), np.array([70_000, 0, 3]),
                                  np.array([0] * 300 + [2] + [0] * 70_000 + [1]), np.array([2**33, 1])],
                         ids=["small", "empty", "uint32-count", "wide-gap", "int64-count"])
def test_a_compact_histogram_reads_back_as_int64_bit_for_bit(hist):
    """Issue 28: histograms stored compactly -- bin gaps and counts in the narrowest unsigned type --
    read back as the same int64 array (a count beyond uint32 keeps int64)."""
    from reliability.montecarlo import _decode_chunk, _encode_chunk
    h = np.asarray(hist, dtype=np.int64)
    stored = _encode_chunk(([(0, 0, {"y": _acc()})], {(0, "y"): h}))
    back = _decode_chunk(stored)[1][(0, "y")]
    assert back.dtype == np.int64 and np.array_equal(back, h)
    assert stored["hist0_count"].dtype.itemsize <= (8 if h.max() > 2**32 else 4)


def _acc():
    from reliability.montecarlo import _Acc
    return _Acc(5, 1.5, 2.5, 0.1, 9.0, np.array([3, 1]), None, 0)


def test_a_checkpoint_of_the_a2_study_is_tens_of_mb_at_1e8_samples(tmp_path):
    """Issue 28: 10^8 samples took about 0.5 GB of chunks (335 kB a 2^16-sample block of the A.2
    study, its eight outputs' sparse histograms as int64). Compressed, gaps and narrow counts: a
    block's chunk under 50 kB, so 10^8 samples (1,526 blocks) under 80 MB."""
    from pathlib import Path

    from flexbarrier.jobs import simulate
    from flexbarrier.study import Study
    study = Study.from_toml(Path(__file__).resolve().parents[2] / "studies" / "a2_probabilistic" / "a2_study.toml")
    simulate(study, samples=10**6, max_time=0.0, out=tmp_path / "run")
    chunks = sorted((tmp_path / "run" / ".checkpoint").glob("chunk-*.npz"))
    assert chunks
    size = max(f.stat().st_size for f in chunks)
    assert size < 50_000 and size * -(-10**8 // 2**16) < 80e6


study_values = st.fixed_dictionaries({
    "mean": st.floats(1.0, 5.0), "std": st.floats(0.1, 0.5), "rho": st.floats(-0.5, 0.5),
    "level": st.floats(1.0, 20.0)})


@settings(max_examples=40, deadline=None)
@given(study_values, st.sampled_from(["mean", "std", "rho", "level"]), st.integers(1, 10**6))
def test_any_edited_value_changes_the_key(values, field, ulp):
    """A property test: one value of the joint or the levels moved (by as little as one ulp) gives
    another fingerprint; the same values give the same one."""
    def key(v):
        joint = Joint({"a": {"distribution": "lognormal", "mean": v["mean"], "std": v["std"]}, "b": LN["b"]},
                      {("a", "b"): v["rho"]})
        return fingerprint((joint, {"y": np.array([v["level"]])}))
    import math
    edited = dict(values)
    edited[field] = math.nextafter(values[field], math.inf)       # the smallest edit a float has
    for _ in range(ulp % 7):
        edited[field] = math.nextafter(edited[field], math.inf)
    assert key(values) == key(dict(values))
    assert key(values) != key(edited)


_KEY_SCRIPT = """
import sys
sys.path.insert(0, {root!r})
from tests.test_model_equivalence import study
from flexbarrier.jobs.engine import run_key
from reliability.fingerprint import fingerprint
for level in ("closed-form", "time-marching", "dynamic-parametric"):
    s = study(level, ["pile-up-lo2000", "run-up"], True, "maximum", 5.0)
    print(run_key(s), fingerprint(s.job_model(seed=1)))
"""


@pytest.mark.slow
def test_the_key_is_the_same_in_another_process():
    """A resume runs in another process, where hash() is salted otherwise: the key must not move
    (sets are hashed sorted; nothing is keyed by id or repr)."""
    import subprocess
    import sys
    from pathlib import Path
    root = str(Path(__file__).resolve().parents[2])
    outs = [subprocess.run([sys.executable, "-c", _KEY_SCRIPT.format(root=root)], capture_output=True, text=True,
                           check=True, env=dict(os.environ, PYTHONHASHSEED=str(seed)), cwd=root).stdout
            for seed in (1, 2)]
    assert outs[0] == outs[1] and len(outs[0].split()) == 6


@pytest.mark.parametrize("reader", ["hydrograph", "catalogue", "sites"])
def test_an_error_never_echoes_a_line_of_a_file_that_is_not_a_table(tmp_path, reader):
    """Issue 28: ``hydrograph = "/etc/passwd"`` printed a password-file line in its error."""
    from flexbarrier.errors import SceneError
    from flexbarrier.io import read_catalogue, read_csv_rows, read_hydrograph
    secret = "root:x:0:0:root:/root:/bin/bash"
    f = tmp_path / "passwd"
    f.write_text(f"{secret}\ndaemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n")
    read = {"hydrograph": read_hydrograph, "catalogue": read_catalogue,
            "sites": lambda p: read_csv_rows(p, "has no sites")}[reader]
    try:
        read(f)
    except SceneError as exc:
        assert "root:x" not in str(exc) and "daemon" not in str(exc), str(exc)
    # a typo in a real header is still shown
    f.write_text("time_s,velocty,depth,width\n0,1,1,1\n")
    if reader == "hydrograph":
        with pytest.raises(SceneError, match="'velocty'"):
            read(f)


def test_a_well_formed_chunk_of_another_layout_is_refused(tmp_path):
    """A chunk with this run's key, index and a matching digest, but arrays of another layout (a
    hand-made file): refused in one line, not a KeyError."""
    from reliability.checkpoints import _digest
    store = tmp_path / "ck"
    chunks = _stopped_run(store)
    with np.load(chunks[1], allow_pickle=False) as z:
        key, index = z["__key__"], z["__index__"]
    arrays = {"names": np.array(["y"])}
    with chunks[1].open("wb") as fh:
        np.savez(fh, **arrays, __key__=key, __index__=index, __digest__=np.array(_digest(arrays)))
    with pytest.raises(CheckpointError, match="another layout"):
        monte_carlo(Flaky(10**6), Joint(LN), 10_000, store=store, **KW)


def test_a_log_of_what_ran_is_not_part_of_the_key():
    """The DEM rung logs each run's wall time: a resume of a DEM-rung study was refused as another
    run's while that log was in the key."""
    from pathlib import Path

    from flexbarrier.dem import DemRung
    from flexbarrier.scene import Scene
    scene = Scene.from_toml(Path(__file__).resolve().parents[2] / "flexbarrier" / "examples" / "section4_dem.toml")
    a = DemRung(scene, {"particles": 2000})
    b = DemRung(scene, {"particles": 2000}, runs=[{"wall_time_s": 12.3}])
    assert fingerprint(a) == fingerprint(b) != fingerprint(DemRung(scene, {"particles": 3000}))


def test_ctrl_c_during_a_checkpoint_write_waits_for_it(tmp_path, monkeypatch):
    """Issue 28: SIGTERM (or Ctrl-C) in the middle of a chunk's write cut numpy's zip writer, whose
    clean-up then raised a ValueError over the KeyboardInterrupt: a traceback and exit 1, not the one
    line and 130. The write now holds the signal for its milliseconds: the chunk is whole, and the
    KeyboardInterrupt comes after it."""
    import signal

    from reliability import checkpoints
    real = np.savez_compressed

    def interrupted(fh, **arrays):
        os.kill(os.getpid(), signal.SIGINT)          # arrives while the zip is being written
        return real(fh, **arrays)
    monkeypatch.setattr(checkpoints.np, "savez_compressed", interrupted)
    # Ctrl-C's KeyboardInterrupt, also where the suite was started with SIGINT ignored (a background job)
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    store = checkpoints._Checkpoints(tmp_path, "k", "chunk-{:06d}.npz", lambda r: {"a": r}, lambda a: a["a"])
    try:
        with pytest.raises(KeyboardInterrupt):
            store.keep(0, np.arange(5))
    finally:
        signal.signal(signal.SIGINT, old)
    monkeypatch.setattr(checkpoints.np, "savez_compressed", real)
    assert np.array_equal(store.load(1)[0], np.arange(5))
    assert not list(tmp_path.glob(".*.part"))
