"""The size limits of a particle shape: at most ``MAX_SHAPE_VERTICES`` points, a mesh file checked from a scan of
its bytes before anything is parsed (a 3 M-vertex OBJ used to hang the loader), the largest accepted input built in
seconds (the vectorised hull path, which gives the loop path's faces), and the refusals named by the scenario
loader and the command line."""

from __future__ import annotations

import struct
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tracdem.cli import app
from tracdem.core.errors import ScenarioError
from tracdem.shapes import ConvexPolyhedron
from tracdem.shapes.polyhedron import MAX_SHAPE_VERTICES, _count, _hull_faces


def on_sphere(n: int, seed: int = 0) -> np.ndarray:
    p = np.random.default_rng(seed).normal(size=(n, 3))
    return p / np.linalg.norm(p, axis=1, keepdims=True)


def write_obj(path: Path, pts: np.ndarray) -> Path:
    with open(path, "w") as f:
        f.write("# points on a sphere\n")
        np.savetxt(f, pts, fmt="v %.9f %.9f %.9f")
        f.write("f 1 2 3\n")
    return path


def test_the_cap():
    assert MAX_SHAPE_VERTICES == 10_000


def test_big_obj_is_refused_fast_naming_the_file_and_the_count(tmp_path: Path):
    path = write_obj(tmp_path / "scan.obj", on_sphere(20_000))
    t = time.perf_counter()
    with pytest.raises(ValueError) as info:
        ConvexPolyhedron.load(path)
    assert time.perf_counter() - t < 5.0
    msg = str(info.value)
    assert str(path) in msg and "20,000 vertices ('v' lines)" in msg and "at most 10,000" in msg
    assert "decimate" in msg and "\n" not in msg


def test_obj_vertices_are_counted_before_parsing(tmp_path: Path, monkeypatch):
    import tracdem.shapes.polyhedron as poly

    def parse(data):
        raise AssertionError("parsed")

    monkeypatch.setattr(poly, "_read_obj", parse)
    with pytest.raises(ValueError, match="10,001 vertices"):
        ConvexPolyhedron.load(write_obj(tmp_path / "a.obj", on_sphere(10_001)))


def test_counting_across_chunks(tmp_path: Path):
    text = b"v 1 2 3\nvn 0 0 1\nv\t4 5 6\n# v 7 8 9\nv 1 1 1\r\nf 1 2 3\n" * 37
    path = tmp_path / "m.obj"
    path.write_bytes(text)
    want = 3 * 37
    for chunk in (1, 2, 3, 5, 7, 64, 1 << 20):
        assert _count(path, (b"\nv ", b"\nv\t"), chunk=chunk) == want
    stl = b"solid s\n facet normal 0 0 1\n  outer loop\n   VERTEX 0 0 0\n   vertex 1 0 0\n   Vertex 0 1 0\n" * 5
    path.write_bytes(stl)
    for chunk in (1, 4, 1 << 20):
        assert _count(path, (b"vertex",), lower=True, chunk=chunk) == 15


def test_big_binary_stl_is_refused_from_its_header(tmp_path: Path):
    n = 50_000
    path = tmp_path / "scan.stl"
    with open(path, "wb") as f:
        f.write(b"\0" * 80 + struct.pack("<I", n))
        f.write(b"\0" * (50 * n))
    t = time.perf_counter()
    with pytest.raises(ValueError) as info:
        ConvexPolyhedron.load(path)
    assert time.perf_counter() - t < 5.0
    assert str(path) in str(info.value) and "50,000 triangles" in str(info.value)


def test_big_ascii_stl_is_refused(tmp_path: Path):
    tri = "facet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 1 0 0\n  vertex 0 1 0\n endloop\nendfacet\n"
    path = tmp_path / "scan.stl"
    path.write_text("solid scan\n" + tri * 40_001 + "endsolid scan\n")
    with pytest.raises(ValueError, match="40,001 triangles"):
        ConvexPolyhedron.load(path)


def test_stl_distinct_vertices_are_capped(tmp_path: Path):
    # 12,000 distinct points as degenerate triangles: few enough triangles for the scan, too many vertices
    pts = on_sphere(12_000).astype(np.float32)
    rec = np.zeros(4_000, dtype=[("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    rec["v"] = pts.reshape(-1, 3, 3)
    path = tmp_path / "cloud.stl"
    path.write_bytes(b"\0" * 80 + struct.pack("<I", len(rec)) + rec.tobytes())
    with pytest.raises(ValueError, match="12,000 distinct vertices"):
        ConvexPolyhedron.load(path)


def test_from_vertices_is_capped():
    with pytest.raises(ValueError, match="10,001 points; a particle shape is the convex hull of at most 10,000"):
        ConvexPolyhedron.from_vertices(on_sphere(10_001))


def test_the_largest_accepted_input_builds(tmp_path: Path):
    path = write_obj(tmp_path / "ok.obj", on_sphere(MAX_SHAPE_VERTICES))
    t = time.perf_counter()
    s = ConvexPolyhedron.load(path)
    took = time.perf_counter() - t
    assert s.n_vertices == MAX_SHAPE_VERTICES and s.n_faces > 1.99 * MAX_SHAPE_VERTICES  # triangles, a few merged
    assert s.volume == pytest.approx(4.0 / 3.0 * np.pi, rel=2e-3)
    assert took < 30.0  # about 1 s on one core (the loop path took 25 s)


@pytest.mark.parametrize("kind", ["sphere", "prism", "mixed"])
def test_the_vectorised_hull_gives_the_loop_s_faces(kind: str):
    t = 2 * np.pi * np.arange(150) / 150
    ring = np.stack([np.cos(t), np.sin(t)], axis=1)
    prism = np.vstack([np.column_stack([ring, -np.ones(150)]), np.column_stack([ring, np.ones(150)])])
    pts = {"sphere": on_sphere(400), "prism": prism, "mixed": np.vstack([on_sphere(300), 0.8 * prism])}[kind]
    va, fa, na, oa = _hull_faces(pts, fast=False)
    vb, fb, nb, ob = _hull_faces(pts, fast=True)
    assert np.array_equal(va, vb) and fa == fb
    np.testing.assert_allclose(nb, na, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ob, oa, rtol=0, atol=1e-14)
    if kind == "prism":
        assert sorted(len(f) for f in fa)[-2:] == [150, 150]


def test_the_shapes_the_engine_takes_keep_the_loop_path(monkeypatch):
    import tracdem.shapes.polyhedron as poly

    def fail(*a, **k):
        raise AssertionError("vectorised path")

    monkeypatch.setattr(poly, "_coplanar_groups_fast", fail)
    for s in (ConvexPolyhedron.cube(1.0), ConvexPolyhedron.prism(6, 1.0, 1.0), ConvexPolyhedron.octahedron(1.0),
              ConvexPolyhedron.from_vertices(on_sphere(60))):
        assert s.n_faces > 0


SCENARIO = """\
[simulation]
end_time = 0.01
output_interval = 0.005

[[materials]]
name = "rock"
density = 2600.0

[contact.particle_particle]
model = "volume"
k_n = 5e7

[[shapes]]
name = "scan"
type = "file"
path = "scan.obj"

[[particles]]
material = "rock"
shape = "scan"
positions = [[0.0, 0.0, 0.0]]
"""


def test_scenario_and_cli_name_the_shape_path(tmp_path: Path):
    from tracdem.io.scenario import load_scenario

    obj = write_obj(tmp_path / "scan.obj", on_sphere(20_000))
    case = tmp_path / "case.toml"
    case.write_text(SCENARIO)
    t = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        load_scenario(case)
    assert time.perf_counter() - t < 5.0
    assert info.value.field == "shapes[0].path"
    assert str(obj) in str(info.value) and "20,000 vertices" in str(info.value)

    result = CliRunner().invoke(app, ["run", str(case), "--out", str(tmp_path / "out")], env={"COLUMNS": "200"})
    assert result.exit_code == 2
    assert "error: shapes[0].path: " in result.stderr and "20,000 vertices" in result.stderr
    assert "Traceback" not in result.output
