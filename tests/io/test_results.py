"""Tests of tracdem.io.results: the results.h5 writer (SWMR, resume) and reader."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import numpy as np
import pytest

from tracdem.core.frame import CONTACT_UNITS, PARTICLE_UNITS, ContactTable, Frame, ParticleFrame
from tracdem.io.results import CONTACT_SPECS, PARTICLE_SPECS, Results, ResultsWriter, open_results

SRC = str(Path(__file__).resolve().parents[2] / "src")


def make_frame(step: int, ids, n_contacts: int, seed: int = 0, n_walls: int = 2) -> Frame:
    """A synthetic frame: particles ``ids`` and ``n_contacts`` contacts (about a third with walls)."""
    rng = np.random.default_rng(seed + 1000 * step)
    ids = np.asarray(ids, dtype=np.int64)
    n = ids.shape[0]
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    particles = ParticleFrame(
        id=ids,
        position=rng.normal(size=(n, 3)),
        velocity=rng.normal(size=(n, 3)),
        angular_velocity=rng.normal(size=(n, 3)),
        orientation=q,
        radius=rng.uniform(0.001, 0.01, n),
        mass=rng.uniform(0.1, 1.0, n),
        material=rng.integers(0, 3, n).astype(np.int32),
    )
    m = n_contacts if n >= 2 else 0
    i = ids[rng.integers(0, n, m)] if m else np.zeros(0, np.int64)
    jj = ids[rng.integers(0, n, m)] if m else np.zeros(0, np.int64)
    wall = rng.random(m) < 0.33
    j = np.where(wall, -1 - rng.integers(0, n_walls, m), jj)
    normal = rng.normal(size=(m, 3))
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    contacts = ContactTable.from_force(
        i=i,
        j=j,
        kind=wall.astype(np.int8),
        point=rng.normal(size=(m, 3)),
        normal=normal,
        depth=rng.uniform(0, 1e-4, m),
        volume=rng.uniform(0, 1e-9, m),
        area=rng.uniform(1e-6, 1e-4, m),
        force=rng.normal(size=(m, 3)),
    )
    return Frame(step=step, time=step * 1e-4, particles=particles, contacts=contacts,
                 kinetic_energy=float(rng.random()))


def assert_particles_equal(a: ParticleFrame, b: ParticleFrame) -> None:
    order = np.argsort(b.id)
    for name in PARTICLE_SPECS:
        x, y = getattr(a, name), np.asarray(getattr(b, name))[order]
        assert x.dtype == np.dtype(PARTICLE_SPECS[name][0]), name
        assert x.shape == y.shape, name
        assert np.array_equal(x, y), name
        assert x.tobytes() == y.astype(x.dtype).tobytes(), name


def assert_contacts_equal(a: ContactTable, b: ContactTable) -> None:
    for name in CONTACT_SPECS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype, name
        assert x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), name


def assert_frames_equal(a: Frame, b: Frame) -> None:
    assert a.step == b.step
    assert a.time == b.time
    assert a.kinetic_energy == b.kinetic_energy
    assert_particles_equal(a.particles, b.particles)
    assert_contacts_equal(a.contacts, b.contacts)


def write_frames(path: Path, frames: list[Frame], **kw) -> None:
    kw.setdefault("capacity", 16)
    kw.setdefault("static", {})
    kw.setdefault("attrs", {})
    with ResultsWriter(path, **kw) as w:
        for fr in frames:
            w.write_frame(fr)


def test_round_trip_every_field_bit_exact(tmp_path: Path) -> None:
    frames = [make_frame(100 * k, np.arange(8), 12, seed=k) for k in range(3)]
    write_frames(tmp_path, frames, capacity=8)
    assert (tmp_path / "results.h5").exists()
    with open_results(tmp_path) as r:
        assert len(r) == 3
        assert np.array_equal(r.steps, [0, 100, 200])
        assert np.array_equal(r.times, [fr.time for fr in frames])
        for k, fr in enumerate(frames):
            assert_frames_equal(r.frame(k), fr)
        assert_frames_equal(r.frame(-1), frames[-1])
        assert_frames_equal(r[1], frames[1])
        assert [f.step for f in r] == [0, 100, 200]
        assert np.array_equal(r.n_contacts, [12, 12, 12])
        with pytest.raises(IndexError):
            r.frame(3)
        with pytest.raises(IndexError):
            r.frame(-4)
    # the .h5 path itself works too
    with open_results(tmp_path / "results.h5") as r:
        assert len(r) == 3


def test_ragged_contacts_and_zero_contact_frame(tmp_path: Path) -> None:
    counts = [5, 0, 17, 1, 0]
    frames = [make_frame(k, np.arange(10), m, seed=3) for k, m in enumerate(counts)]
    write_frames(tmp_path, frames, capacity=10)
    with open_results(tmp_path) as r:
        assert np.array_equal(r.n_contacts, counts)
        for k, fr in enumerate(frames):
            c = r.contacts(k)
            assert len(c) == counts[k]
            assert_contacts_equal(c, fr.contacts)
        assert r.contacts(1).force.shape == (0, 3)
    with h5py.File(tmp_path / "results.h5", "r") as f:
        assert np.array_equal(f["frames/contact_offset"][:], np.concatenate([[0], np.cumsum(counts)]))
        assert f["contacts/force"].shape == (sum(counts), 3)


def test_growing_particle_count_inactive_rows(tmp_path: Path) -> None:
    frames = [
        make_frame(0, [0, 1], 1),
        make_frame(1, [0, 1, 2, 3], 3),
        make_frame(2, [3, 0, 5, 2, 1], 4),  # unsorted ids, id 4 not (yet) active
    ]
    write_frames(tmp_path, frames, capacity=8)
    with h5py.File(tmp_path / "results.h5", "r") as f:
        ids = f["particles/id"][:]
        assert ids.shape == (3, 8)
        assert np.array_equal(ids[0], [0, 1, -1, -1, -1, -1, -1, -1])
        assert np.array_equal(ids[2], [0, 1, 2, 3, -1, 5, -1, -1])
        assert np.isnan(f["particles/position"][0, 2:]).all()
        assert np.isnan(f["particles/orientation"][2, 4]).all()
        assert np.isnan(f["particles/radius"][1, 4:]).all()
        assert (f["particles/material"][0, 2:] == -1).all()
        assert np.array_equal(f["frames/n_particles"][:], [2, 4, 5])
    with open_results(tmp_path) as r:
        for k, fr in enumerate(frames):
            p = r.particles(k)
            assert len(p) == len(fr.particles)
            assert np.all(np.diff(p.id) > 0)  # read back in id order
            assert_particles_equal(p, fr.particles)


def test_capacity_grows_for_larger_ids(tmp_path: Path) -> None:
    frames = [make_frame(0, [0, 1, 2], 2), make_frame(1, [0, 1, 2, 9, 20], 2)]
    with ResultsWriter(tmp_path, capacity=4, static={}, attrs={}) as w:
        for fr in frames:
            w.write_frame(fr)
        assert w.capacity >= 21
    with open_results(tmp_path) as r:
        assert r.capacity >= 21
        assert_particles_equal(r.particles(0), frames[0].particles)
        assert_particles_equal(r.particles(1), frames[1].particles)


def test_bad_frames_are_rejected(tmp_path: Path) -> None:
    with ResultsWriter(tmp_path, capacity=4, static={}, attrs={}) as w:
        fr = make_frame(0, [0, 1, 1], 0)
        with pytest.raises(ValueError, match="unique"):
            w.write_frame(fr)
        fr = make_frame(0, [0, 1], 0)
        fr.particles.position = fr.particles.position[:, :2]
        with pytest.raises(ValueError, match="position"):
            w.write_frame(fr)
    with pytest.raises(ValueError):
        ResultsWriter(tmp_path / "x", capacity=0, static={}, attrs={})


def test_units_and_descriptions(tmp_path: Path) -> None:
    write_frames(tmp_path, [make_frame(0, np.arange(4), 3)], static={"walls/normal": np.eye(3)},
                 static_units={"walls/normal": "-"}, frame_scalars=("coordination",))
    with h5py.File(tmp_path / "results.h5", "r") as f:
        datasets: list[h5py.Dataset] = []
        f.visititems(lambda name, obj: datasets.append(obj) if isinstance(obj, h5py.Dataset) else None)
        assert len(datasets) >= len(PARTICLE_UNITS) + len(CONTACT_UNITS) + 5
        for ds in datasets:
            assert "unit" in ds.attrs, ds.name
            assert ds.attrs["description"], ds.name
        for name, unit in PARTICLE_UNITS.items():
            assert f[f"particles/{name}"].attrs["unit"] == unit
        for name, unit in CONTACT_UNITS.items():
            assert f[f"contacts/{name}"].attrs["unit"] == unit
        assert f["frames/time"].attrs["unit"] == "s"
        assert f["frames/kinetic_energy"].attrs["unit"] == "J"
        assert f["static/walls/normal"].attrs["unit"] == "-"


def test_static_attrs_and_scenario(tmp_path: Path) -> None:
    toml = '[simulation]\ndt = 1e-5\nname = "drop"\n'
    static = {"materials/density": np.array([2500.0, 7800.0]), "walls/points": np.arange(12.0).reshape(4, 3),
              "note": "hello"}
    attrs = {"dt": 1e-5, "version": "0.1.0", "n_steps": 1000, "gpu": False, "scenario_toml": toml}
    write_frames(tmp_path, [make_frame(0, [0, 1], 1)], static=static, attrs=attrs)
    with open_results(tmp_path) as r:
        a = r.attrs
        assert a["dt"] == 1e-5 and isinstance(a["dt"], float)
        assert a["version"] == "0.1.0"
        assert a["n_steps"] == 1000 and isinstance(a["n_steps"], int)
        assert a["gpu"] is False
        assert a["scenario_toml"] == toml
        assert r.scenario_toml == toml
        assert a["format"] == "tracdem.results"
        s = r.static
        assert set(s) == set(static)
        assert np.array_equal(s["materials/density"], static["materials/density"])
        assert np.array_equal(s["walls/points"], static["walls/points"])
        assert s["note"] == "hello"
    with pytest.raises(TypeError):
        ResultsWriter(tmp_path / "bad", capacity=2, static={}, attrs={"x": None})


def test_frame_scalars_from_extra(tmp_path: Path) -> None:
    frames = [make_frame(k, [0, 1], 1) for k in range(3)]
    frames[0].extra = {"coordination": 2.5}
    frames[2].extra = {"coordination": 3.0, "other": 1.0}
    with ResultsWriter(tmp_path, capacity=2, static={}, attrs={}, frame_scalars=["coordination"]) as w:
        w.write_frame(frames[0])
        w.write_frame(frames[1])
        with pytest.warns(UserWarning, match="other"):
            w.write_frame(frames[2])
    with open_results(tmp_path) as r:
        assert r.frame(0).extra == {"coordination": 2.5}
        assert np.isnan(r.frame(1).extra["coordination"])
        assert r.frame(2).extra == {"coordination": 3.0}


def test_resume_truncates_later_frames(tmp_path: Path) -> None:
    first = [make_frame(10 * k, np.arange(3 + k), 2 * k + 1, seed=1) for k in range(5)]
    write_frames(tmp_path, first, capacity=8, attrs={"dt": 1.0})
    resume_step = first[2].step
    second = [make_frame(10 * k, np.arange(3 + k), 3 * k, seed=2) for k in (3, 4)]
    with ResultsWriter(tmp_path, capacity=8, static={}, attrs={"dt": 1.0}, resume_after_step=resume_step) as w:
        assert w.n_frames == 3
        for fr in second:
            w.write_frame(fr)
    expected = first[:3] + second
    with open_results(tmp_path) as r:
        assert len(r) == 5
        assert np.array_equal(r.steps, [0, 10, 20, 30, 40])
        for k, fr in enumerate(expected):
            assert_frames_equal(r.frame(k), fr)
    with h5py.File(tmp_path / "results.h5", "r") as f:
        n_total = sum(len(fr.contacts) for fr in expected)
        assert f["contacts/i"].shape[0] == n_total
        assert f["frames/contact_offset"][-1] == n_total
        assert f["frames/contact_offset"].shape == (6,)


def test_resume_keeps_everything_up_to_step(tmp_path: Path) -> None:
    frames = [make_frame(10 * k, np.arange(4), 2) for k in range(3)]
    write_frames(tmp_path, frames)
    # resuming after the last step keeps every frame, a step between frames keeps those before it
    with ResultsWriter(tmp_path, capacity=16, static={}, attrs={}, resume_after_step=1000) as w:
        assert w.n_frames == 3
    with ResultsWriter(tmp_path, capacity=16, static={}, attrs={}, resume_after_step=15) as w:
        assert w.n_frames == 2
    with open_results(tmp_path) as r:
        assert np.array_equal(r.steps, [0, 10])
    # resume with no file yet starts a new one
    with ResultsWriter(tmp_path / "new", capacity=4, static={}, attrs={}, resume_after_step=50) as w:
        assert w.n_frames == 0
        w.write_frame(frames[0])
    with open_results(tmp_path / "new") as r:
        assert len(r) == 1


def test_new_writer_without_resume_replaces_file(tmp_path: Path) -> None:
    write_frames(tmp_path, [make_frame(k, [0, 1], 1) for k in range(3)])
    write_frames(tmp_path, [make_frame(7, [0, 1], 1)])
    with open_results(tmp_path) as r:
        assert np.array_equal(r.steps, [7])


WRITER_SCRIPT = """
import os, sys
sys.path.insert(0, {src!r})
sys.path.insert(0, {tests!r})
from test_results import make_frame
from tracdem.io.results import ResultsWriter
w = ResultsWriter({path!r}, capacity=8, static={{}}, attrs={{"dt": 0.5}})
for k in range(3):
    w.write_frame(make_frame(10 * k, range(4 + k), 3 + k))
{tail}
"""


def run_writer(path: Path, tail: str, **popen) -> subprocess.Popen | subprocess.CompletedProcess:
    code = textwrap.dedent(WRITER_SCRIPT).format(src=SRC, tests=str(Path(__file__).parent), path=str(path),
                                                tail=textwrap.dedent(tail))
    if popen:
        return subprocess.Popen([sys.executable, "-c", code], text=True, **popen)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


def test_killed_writer_leaves_finished_frames_readable(tmp_path: Path) -> None:
    proc = run_writer(tmp_path, "os._exit(1)")
    assert proc.returncode == 1, proc.stderr
    expected = [make_frame(10 * k, range(4 + k), 3 + k) for k in range(3)]
    with open_results(tmp_path) as r:
        assert len(r) == 3
        for k, fr in enumerate(expected):
            assert_frames_equal(r.frame(k), fr)
        assert r.attrs["dt"] == 0.5
    # a crashed file can still be resumed: it is rewritten with the kept frames, then appended to
    with ResultsWriter(tmp_path, capacity=8, static={}, attrs={"dt": 0.5}, resume_after_step=10) as w:
        assert w.n_frames == 2
        w.write_frame(make_frame(20, range(3), 1, seed=9))
    assert not list(tmp_path.glob("*.tmp"))
    with open_results(tmp_path) as r:
        assert np.array_equal(r.steps, [0, 10, 20])
        assert_frames_equal(r.frame(0), expected[0])
        assert_frames_equal(r.frame(1), expected[1])
        assert_frames_equal(r.frame(2), make_frame(20, range(3), 1, seed=9))
        assert r.attrs["dt"] == 0.5


def test_reader_follows_a_file_being_written(tmp_path: Path) -> None:
    tail = """
    print("ready", flush=True)
    sys.stdin.readline()
    w.write_frame(make_frame(30, range(8), 2))
    print("ready", flush=True)
    sys.stdin.readline()
    os._exit(0)
    """
    proc = run_writer(tmp_path, tail, stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        assert proc.stdout.readline().strip() == "ready"
        r = Results(tmp_path)
        assert len(r) == 3
        proc.stdin.write("go\n")
        proc.stdin.flush()
        assert proc.stdout.readline().strip() == "ready"
        assert len(r) == 3
        r.refresh()
        assert len(r) == 4
        assert r.frame(-1).step == 30
        assert len(r.particles(3)) == 8
        r.close()
        proc.stdin.write("go\n")
        proc.stdin.flush()
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_h5py_only_reading_as_documented(tmp_path: Path) -> None:
    frames = [make_frame(k, np.arange(6), m) for k, m in enumerate([4, 0, 6])]
    write_frames(tmp_path, frames)
    k = 2
    # the example of docs/output-format.md
    with h5py.File(tmp_path / "results.h5", "r", swmr=True) as f:
        off = f["frames/contact_offset"]
        a, b = off[k], off[k + 1]
        force = f["contacts/force"][a:b]
        i, j = f["contacts/i"][a:b], f["contacts/j"][a:b]
        active = f["particles/id"][k] >= 0
        pos = f["particles/position"][k][active]
    assert np.array_equal(force, frames[k].contacts.force)
    assert np.array_equal(i, frames[k].contacts.i) and np.array_equal(j, frames[k].contacts.j)
    assert np.array_equal(pos, frames[k].particles.position)


def test_dataframes(tmp_path: Path) -> None:
    pd = pytest.importorskip("pandas")
    fr = make_frame(0, np.arange(5), 7)
    write_frames(tmp_path, [fr])
    with open_results(tmp_path) as r:
        dc = r.contacts_dataframe(0)
        dp = r.particles_dataframe(0)
    assert isinstance(dc, pd.DataFrame) and len(dc) == 7
    assert {"i", "j", "kind", "force_x", "force_y", "force_z", "traction_magnitude", "point_z"} <= set(dc.columns)
    assert np.array_equal(dc["force_y"].to_numpy(), fr.contacts.force[:, 1])
    assert {"id", "position_x", "orientation_w", "radius"} <= set(dp.columns)
    assert len(dp) == 5


def test_dataframe_without_pandas(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    write_frames(tmp_path, [make_frame(0, np.arange(3), 2)])
    monkeypatch.setitem(sys.modules, "pandas", None)
    with open_results(tmp_path) as r:
        with pytest.raises(ImportError, match="pandas"):
            r.contacts_dataframe(0)
        with pytest.raises(ImportError, match="pandas"):
            r.particles_dataframe(0)


def test_specs_match_frame_dataclasses() -> None:
    from dataclasses import fields

    assert set(PARTICLE_SPECS) == set(PARTICLE_UNITS) == {f.name for f in fields(ParticleFrame)}
    assert set(CONTACT_SPECS) == set(CONTACT_UNITS) == {f.name for f in fields(ContactTable)}
    empty = ContactTable.empty()
    for name, (dtype, trail, _) in CONTACT_SPECS.items():
        assert getattr(empty, name).dtype == np.dtype(dtype), name
        assert getattr(empty, name).shape == (0,) + trail, name


def test_half_written_frame_is_ignored_and_dropped_on_resume(tmp_path: Path) -> None:
    frames = [make_frame(10 * k, np.arange(4), 3) for k in range(3)]
    write_frames(tmp_path, frames, capacity=4)
    # simulate a writer that died inside frame 3: contacts and particles grown, step not yet written
    with h5py.File(tmp_path / "results.h5", "r+") as f:
        for name in CONTACT_SPECS:
            ds = f["contacts"][name]
            ds.resize((ds.shape[0] + 5,) + ds.shape[1:])
        for name in PARTICLE_SPECS:
            ds = f["particles"][name]
            ds.resize((4,) + ds.shape[1:])
        for name in ("time", "kinetic_energy", "n_particles", "step"):
            f["frames"][name].resize((4,))  # step reads its fill value -1
        f["frames/contact_offset"].resize((5,))
        f["frames/contact_offset"][4] = f["frames/contact_offset"][3] + 5
    with open_results(tmp_path) as r:
        assert len(r) == 3
        assert_frames_equal(r.frame(-1), frames[-1])
    with ResultsWriter(tmp_path, capacity=6, static={}, attrs={}, resume_after_step=10**9) as w:
        assert w.n_frames == 3
        assert w.capacity == 6
        w.write_frame(make_frame(30, np.arange(6), 2))
    with open_results(tmp_path) as r:
        assert np.array_equal(r.steps, [0, 10, 20, 30])
        assert_frames_equal(r.frame(1), frames[1])
        assert len(r.particles(3)) == 6
        assert r.h5["contacts/i"].shape[0] == 3 * 3 + 2


def test_a_frame_interrupted_part_way_is_rolled_back(tmp_path):
    """Ctrl-C (or a full disk) in the middle of a frame: its contact and particle rows were already appended when
    the interruption came; the writer puts every dataset back to the last complete frame, so a reader sees one
    consistent frame (before: datasets of different lengths, and an IndexError in ``tracdem info``)."""
    import dataclasses

    class Interrupt:
        def __float__(self):
            raise KeyboardInterrupt

    path = tmp_path / "results.h5"
    with ResultsWriter(path, capacity=4, static={}, attrs={}) as w:
        w.write_frame(make_frame(0, [0, 1, 2], 3))
        bad = dataclasses.replace(make_frame(10, [0, 1, 2, 3], 5), kinetic_energy=Interrupt())
        with pytest.raises(KeyboardInterrupt):
            w.write_frame(bad)
    import h5py

    with h5py.File(path, "r") as f:  # every dataset holds the one complete frame, no more
        assert {f["particles"][name].shape[0] for name in f["particles"]} == {1}
        assert {f["contacts"][name].shape[0] for name in f["contacts"]} == {3}
        assert f["frames/contact_offset"].shape[0] == 2
    with open_results(path) as res:
        assert len(res) == 1 and list(res.steps) == [0]
        res.verify()
        assert len(res.frame(0).contacts) == 3
