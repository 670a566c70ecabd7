"""Tests of tracdem.io.vtk: the .vtu files parse with xml.etree and hold the right points, cells and data."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from tracdem.core.frame import ContactTable, Frame, ParticleFrame
from tracdem.io.vtk import VtkSeriesWriter, read_pvd, read_vtu, write_vtu

VTK_VERTEX, VTK_LINE, VTK_POLYLINE, VTK_POLYGON = 1, 3, 4, 7


def make_frame(step: int, n: int, pairs: list[tuple[int, int]], time: float | None = None) -> Frame:
    rng = np.random.default_rng(step)
    ids = np.arange(n, dtype=np.int64) * 2  # ids are not row numbers
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    particles = ParticleFrame(
        id=ids,
        position=rng.normal(size=(n, 3)),
        velocity=rng.normal(size=(n, 3)),
        angular_velocity=rng.normal(size=(n, 3)),
        orientation=q,
        radius=rng.uniform(0.001, 0.01, n),
        mass=rng.uniform(0.1, 1.0, n),
        material=np.ones(n, np.int32),
    )
    m = len(pairs)
    i = np.array([ids[a] for a, _ in pairs], dtype=np.int64)
    j = np.array([ids[b] if b >= 0 else b for _, b in pairs], dtype=np.int64)  # b < 0: wall code -1 - wall_id
    contacts = ContactTable.from_force(
        i=i, j=j, kind=(j < 0).astype(np.int8), point=rng.normal(size=(m, 3)),
        normal=np.tile([0.0, 1.0, 0.0], (m, 1)), depth=rng.uniform(0, 1e-4, m), volume=rng.uniform(0, 1e-9, m),
        area=rng.uniform(1e-6, 1e-4, m), force=rng.normal(size=(m, 3)),
    )
    return Frame(step=step, time=step * 1e-3 if time is None else time, particles=particles, contacts=contacts)


def xml_header(path: Path) -> ET.Element:
    """The XML part of a .vtu with raw appended data, parsed with xml.etree."""
    raw = path.read_bytes()
    cut = raw.find(b"<AppendedData")
    assert cut > 0
    assert raw.rstrip().endswith(b"</AppendedData>\n</VTKFile>") or raw.rstrip().endswith(b"</VTKFile>")
    return ET.fromstring(raw[:cut] + b"</VTKFile>")


def piece_counts(path: Path) -> tuple[int, int]:
    piece = xml_header(path).find("UnstructuredGrid/Piece")
    return int(piece.get("NumberOfPoints")), int(piece.get("NumberOfCells"))


def test_series_files_and_pvd(tmp_path: Path) -> None:
    frames = [
        make_frame(0, 4, [(0, 1), (1, 2), (3, -1)]),
        make_frame(50, 5, []),  # no contacts
        make_frame(100, 6, [(0, -3), (4, 5)]),
    ]
    w = VtkSeriesWriter(tmp_path)
    for fr in frames:
        w.write_frame(fr)
    vtk = tmp_path / "vtk"
    for k, fr in enumerate(frames):
        p, c = vtk / f"particles_{k:06d}.vtu", vtk / f"contacts_{k:06d}.vtu"
        assert piece_counts(p) == (len(fr.particles), len(fr.particles))
        n_pp = int(np.sum(fr.contacts.j >= 0))
        n_w = len(fr.contacts) - n_pp
        assert piece_counts(c) == (3 * n_pp + 2 * n_w, len(fr.contacts))
        root = xml_header(c)
        names = {el.get("Name") for el in root.find("UnstructuredGrid/Piece/CellData").findall("DataArray")}
        assert {"force", "force_normal", "force_tangential", "traction", "traction_magnitude", "area", "depth",
                "volume", "i", "j", "kind"} <= names
        names = {el.get("Name") for el in xml_header(p).find("UnstructuredGrid/Piece/PointData")}
        assert {"radius", "velocity", "angular_velocity", "speed", "id", "material", "mass"} <= names
    for kind in ("particles", "contacts"):
        root = ET.parse(tmp_path / f"{kind}.pvd").getroot()
        assert root.get("type") == "Collection"
        sets = root.findall("Collection/DataSet")
        assert [float(ds.get("timestep")) for ds in sets] == [fr.time for fr in frames]
        assert [ds.get("file") for ds in sets] == [f"vtk/{kind}_{k:06d}.vtu" for k in range(3)]
        for ds in sets:
            assert (tmp_path / ds.get("file")).exists()
    assert not list(tmp_path.rglob("*.tmp"))


def test_particle_data_values(tmp_path: Path) -> None:
    fr = make_frame(7, 5, [])
    VtkSeriesWriter(tmp_path).write_frame(fr)
    d = read_vtu(tmp_path / "vtk/particles_000000.vtu")
    p = fr.particles
    assert np.array_equal(d["points"], p.position)
    assert np.array_equal(d["types"], np.full(5, VTK_VERTEX))
    pd = d["point_data"]
    assert np.array_equal(pd["radius"], p.radius)
    assert np.array_equal(pd["velocity"], p.velocity)
    assert np.array_equal(pd["angular_velocity"], p.angular_velocity)
    assert np.allclose(pd["speed"], np.linalg.norm(p.velocity, axis=1))
    assert np.array_equal(pd["id"], p.id)
    assert np.array_equal(pd["material"], p.material)
    assert np.array_equal(pd["mass"], p.mass)
    assert d["field_data"]["TimeValue"][0] == fr.time
    assert d["field_data"]["step"][0] == 7


def test_contact_geometry_and_cell_data(tmp_path: Path) -> None:
    fr = make_frame(3, 4, [(0, 1), (2, -1), (3, 2)])
    VtkSeriesWriter(tmp_path).write_frame(fr)
    d = read_vtu(tmp_path / "vtk/contacts_000000.vtu")
    pos, c = fr.particles.position, fr.contacts
    row = {int(pid): k for k, pid in enumerate(fr.particles.id)}
    assert np.array_equal(d["types"], [VTK_POLYLINE, VTK_LINE, VTK_POLYLINE])
    assert np.array_equal(d["offsets"], [3, 5, 8])
    pts = d["points"][d["connectivity"]]
    # contact 0: centre i -> contact point -> centre j
    assert np.array_equal(pts[0:3], [pos[row[int(c.i[0])]], c.point[0], pos[row[int(c.j[0])]]])
    # contact 1, a wall: centre i -> contact point
    assert np.array_equal(pts[3:5], [pos[row[int(c.i[1])]], c.point[1]])
    assert np.array_equal(pts[5:8], [pos[row[int(c.i[2])]], c.point[2], pos[row[int(c.j[2])]]])
    cd = d["cell_data"]
    for name in ("force", "force_normal", "force_tangential", "traction", "traction_magnitude", "area", "depth",
                 "volume", "i", "j", "kind"):
        assert np.array_equal(cd[name], getattr(c, name)), name
    assert cd["j"][1] == -1


def test_zero_contacts_and_zero_particles(tmp_path: Path) -> None:
    fr = make_frame(0, 0, [])
    VtkSeriesWriter(tmp_path).write_frame(fr)
    for kind in ("particles", "contacts"):
        path = tmp_path / f"vtk/{kind}_000000.vtu"
        assert piece_counts(path) == (0, 0)
        d = read_vtu(path)
        assert d["points"].shape == (0, 3)
        data = d["point_data"] if kind == "particles" else d["cell_data"]
        assert data and all(a.shape[0] == 0 for a in data.values())
    assert read_vtu(tmp_path / "vtk/contacts_000000.vtu")["cell_data"]["force"].shape == (0, 3)


def test_walls(tmp_path: Path) -> None:
    square = np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]], dtype=float)
    tri = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float)
    w = VtkSeriesWriter(tmp_path)
    w.write_frame(make_frame(0, 2, [(0, -1)]), walls=[square, tri])
    path = tmp_path / "vtk/walls.vtu"
    assert piece_counts(path) == (7, 2)
    d = read_vtu(path)
    assert np.array_equal(d["types"], [VTK_POLYGON, VTK_POLYGON])
    assert np.array_equal(d["offsets"], [4, 7])
    assert np.array_equal(d["points"][d["connectivity"]], np.concatenate([square, tri]))
    assert np.array_equal(d["cell_data"]["wall_id"], [0, 1])
    # written once: later frames leave it alone
    mtime = path.stat().st_mtime_ns
    w.write_frame(make_frame(1, 2, []), walls=[tri])
    assert path.stat().st_mtime_ns == mtime
    with pytest.raises(ValueError):
        w.write_walls([np.zeros((2, 3))])


def test_resume_series(tmp_path: Path) -> None:
    w = VtkSeriesWriter(tmp_path)
    for k in range(5):
        w.write_frame(make_frame(10 * k, 3, [(0, 1)]))
    w = VtkSeriesWriter(tmp_path, resume_after_step=20)
    assert w.n_frames == 3
    assert not (tmp_path / "vtk/particles_000003.vtu").exists()
    w.write_frame(make_frame(30, 4, [(0, 1), (1, -1)], time=0.5))
    entries = read_pvd(tmp_path / "contacts.pvd")
    assert [t for t, _ in entries] == [0.0, 0.01, 0.02, 0.5]
    assert entries[-1][1] == "vtk/contacts_000003.vtu"
    assert piece_counts(tmp_path / "vtk/contacts_000003.vtu") == (5, 2)
    assert not (tmp_path / "vtk/particles_000004.vtu").exists()


def test_contact_to_missing_particle_is_an_error(tmp_path: Path) -> None:
    fr = make_frame(0, 3, [(0, 1)])
    fr.contacts.j[:] = 99
    with pytest.raises(ValueError, match="not in the frame"):
        VtkSeriesWriter(tmp_path).write_frame(fr)


def test_write_vtu_validates(tmp_path: Path) -> None:
    with pytest.raises(ValueError):
        write_vtu(tmp_path / "x.vtu", np.zeros((2, 3)), [0, 1], [1], [1, 1])
    with pytest.raises(ValueError):
        write_vtu(tmp_path / "x.vtu", np.zeros((2, 3)), [0, 1], [1, 2], [1, 1], point_data={"a": np.zeros(3)})
    assert not list(tmp_path.iterdir())


def test_vtk_reader_if_available(tmp_path: Path) -> None:
    import vtk  # the reference reader (a test dependency)
    fr = make_frame(1, 4, [(0, 1), (2, -2)])
    w = VtkSeriesWriter(tmp_path)
    w.write_frame(fr)
    w.write_frame(make_frame(2, 4, []))
    expected = (("particles_000000", 4, 4), ("contacts_000000", 5, 2), ("contacts_000001", 0, 0))
    for name, n_points, n_cells in expected:
        reader = vtk.vtkXMLUnstructuredGridReader()
        reader.SetFileName(str(tmp_path / "vtk" / f"{name}.vtu"))
        reader.Update()
        grid = reader.GetOutput()
        assert (grid.GetNumberOfPoints(), grid.GetNumberOfCells()) == (n_points, n_cells)


# ---------------------------------------------------------------- polyhedra (and spheres mixed with them)

VTK_POLYHEDRON = 42


def _shapes() -> list:
    from tracdem.shapes import ConvexPolyhedron

    return [ConvexPolyhedron.cube(0.01), ConvexPolyhedron.cuboid(0.02, 0.006, 0.012),
            ConvexPolyhedron.prism(6, 0.006, 0.008), ConvexPolyhedron.tetrahedron(0.01)]


def poly_frame(shape_of_row: list[int], step: int = 4, time: float = 0.35000000000000003,
               ) -> tuple[Frame, np.ndarray]:
    """A frame whose rows have the shapes ``shape_of_row`` (-1: a sphere), random poses, ids not the row
    numbers; and the ``particle_shape`` table (by id) that goes with it."""
    from scipy.spatial.transform import Rotation

    fr = make_frame(step, len(shape_of_row), [], time=time)
    n = len(shape_of_row)
    ids = (np.arange(n, dtype=np.int64) * 3 + 1)[::-1].copy()  # not row numbers, not sorted
    fr.particles.id = ids
    fr.particles.orientation = Rotation.random(n, random_state=step).as_quat() if n else np.zeros((0, 4))
    fr.particles.material = np.arange(n, dtype=np.int32) % 3
    particle_shape = np.full(int(ids.max(initial=0)) + 5, -7, np.int64)  # ids not in the frame: never read
    particle_shape[ids] = shape_of_row
    return fr, particle_shape


def read_with_vtk(path: Path):
    import vtk

    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


def vtk_array(data, name: str) -> np.ndarray:
    from vtk.util.numpy_support import vtk_to_numpy

    arr = data.GetArray(name)
    assert arr is not None, name
    return vtk_to_numpy(arr)


def face_stream(grid, cell: int) -> list[list[int]]:
    import vtk

    ids = vtk.vtkIdList()
    grid.GetFaceStream(cell, ids)
    s = [ids.GetId(k) for k in range(ids.GetNumberOfIds())]
    faces, k = [], 1
    for _ in range(s[0]):
        faces.append(s[k + 1 : k + 1 + s[k]])
        k += 1 + s[k]
    assert k == len(s)
    return faces


def cell_sizes(grid):
    import vtk

    f = vtk.vtkCellSizeFilter()
    f.SetInputData(grid)
    f.SetComputeVolume(True)
    f.Update()
    return f.GetOutput()


def volume_and_centroid(points: np.ndarray, faces: list[list[int]]) -> tuple[float, np.ndarray]:
    """Divergence theorem over the faces (fans of triangles), about the first point for accuracy."""
    ref = points[faces[0][0]]
    vol, mom = 0.0, np.zeros(3)
    for f in faces:
        a = points[f[0]] - ref
        for b, c in zip(points[f[1:-1]] - ref, points[f[2:]] - ref):
            d = float(np.dot(a, np.cross(b, c))) / 6.0
            vol += d
            mom += d * (a + b + c) / 4.0
    return vol, ref + mom / vol


@pytest.mark.parametrize("shape_of_row", [[0, 1, 2, 3, 0], [0, -1, 2, -1, 3, 1, -1]], ids=["polyhedra", "mixed"])
def test_polyhedra_are_closed_vtk_polyhedron_cells(tmp_path: Path, shape_of_row: list[int]) -> None:
    from scipy.spatial.transform import Rotation

    shapes = _shapes()
    fr, particle_shape = poly_frame(shape_of_row)
    VtkSeriesWriter(tmp_path, shapes=shapes, particle_shape=particle_shape).write_frame(fr)
    grid = read_with_vtk(tmp_path / "vtk/particles_000000.vtu")
    p = fr.particles
    n = len(p)
    poly = np.array(shape_of_row) >= 0
    pts = np.array([grid.GetPoint(k) for k in range(grid.GetNumberOfPoints())])
    # one cell per particle, in row order: a polyhedron per polyhedron, a vertex per sphere
    assert grid.GetNumberOfCells() == n
    assert sum(grid.GetCellType(k) == VTK_POLYHEDRON for k in range(n)) == int(poly.sum())
    assert grid.GetNumberOfPoints() == sum(shapes[s].n_vertices if s >= 0 else 1 for s in shape_of_row)
    cell_volume = vtk_array(cell_sizes(grid).GetCellData(), "Volume")
    for k, s in enumerate(shape_of_row):
        if s < 0:
            assert grid.GetCellType(k) == VTK_VERTEX
            cell = grid.GetCell(k)
            assert np.array_equal(pts[cell.GetPointId(0)], p.position[k])
            continue
        assert grid.GetCellType(k) == VTK_POLYHEDRON
        faces = face_stream(grid, k)
        cell_points = {grid.GetCell(k).GetPointId(m) for m in range(grid.GetCell(k).GetNumberOfPoints())}
        assert len(faces) == shapes[s].n_faces and {v for f in faces for v in f} == cell_points
        # closed and consistently oriented: every edge once in each direction, so shared by exactly two faces
        directed = [(f[m], f[(m + 1) % len(f)]) for f in faces for m in range(len(f))]
        assert len(set(directed)) == len(directed)
        assert all((b, a) in set(directed) for a, b in directed)
        undirected = {}
        for a, b in directed:
            undirected[frozenset((a, b))] = undirected.get(frozenset((a, b)), 0) + 1
        assert set(undirected.values()) == {2}
        # volume (positive: faces outward) and centroid = the particle's position
        vol, centroid = volume_and_centroid(pts, faces)
        assert vol == pytest.approx(shapes[s].volume, rel=1e-9)
        assert cell_volume[k] == pytest.approx(shapes[s].volume, rel=1e-9)  # VTK's own measure agrees
        assert np.allclose(centroid, p.position[k], rtol=0, atol=1e-12)
        # the vertices are the shape's in the particle's pose
        world = Rotation.from_quat(p.orientation[k]).apply(shapes[s].vertices) + p.position[k]
        got = pts[sorted(cell_points)]
        assert np.allclose(np.sort(got, axis=0), np.sort(world, axis=0), rtol=0, atol=1e-12)
    # cell data once per particle
    cd = grid.GetCellData()
    for name in ("id", "shape", "speed", "velocity", "angular_velocity", "orientation", "material", "mass",
                 "radius"):
        assert vtk_array(cd, name).shape[0] == n, name
    assert np.array_equal(vtk_array(cd, "id"), p.id)
    assert np.array_equal(vtk_array(cd, "orientation"), p.orientation)
    assert vtk_array(cd, "orientation").shape == (n, 4)
    assert np.array_equal(vtk_array(cd, "material"), p.material)
    assert np.array_equal(vtk_array(cd, "shape"), shape_of_row)
    assert np.array_equal(vtk_array(cd, "radius"), p.radius)
    assert np.array_equal(vtk_array(cd, "mass"), p.mass)
    assert np.array_equal(vtk_array(cd, "velocity"), p.velocity)
    assert np.array_equal(vtk_array(cd, "angular_velocity"), p.angular_velocity)
    assert np.allclose(vtk_array(cd, "speed"), np.linalg.norm(p.velocity, axis=1))
    # point data for glyphs: a sphere's radius at its centre, 0 at polyhedron vertices; id of the point's particle
    pd = grid.GetPointData()
    owner = np.empty(grid.GetNumberOfPoints(), np.int64)
    for k in range(n):
        for m in range(grid.GetCell(k).GetNumberOfPoints()):
            owner[grid.GetCell(k).GetPointId(m)] = k
    assert np.array_equal(vtk_array(pd, "radius"), np.where(poly, 0.0, p.radius)[owner])
    assert np.array_equal(vtk_array(pd, "id"), p.id[owner])
    assert np.array_equal(vtk_array(pd, "material"), p.material[owner])
    assert np.allclose(vtk_array(pd, "speed"), np.linalg.norm(p.velocity, axis=1)[owner])
    assert vtk_array(grid.GetFieldData(), "TimeValue")[0] == fr.time


def test_polyhedra_read_vtu_and_empty_frames(tmp_path: Path) -> None:
    shapes = _shapes()
    fr, particle_shape = poly_frame([2, -1, 0])
    w = VtkSeriesWriter(tmp_path, shapes=shapes, particle_shape=particle_shape)
    w.write_frame(fr)
    d = read_vtu(tmp_path / "vtk/particles_000000.vtu")
    n0, n2 = shapes[2].n_vertices, shapes[0].n_vertices
    assert np.array_equal(d["types"], [VTK_POLYHEDRON, VTK_VERTEX, VTK_POLYHEDRON])
    assert np.array_equal(d["offsets"], [n0, n0 + 1, n0 + 1 + n2])
    len0 = 1 + sum(1 + len(f) for f in shapes[2].faces)
    len2 = 1 + sum(1 + len(f) for f in shapes[0].faces)
    assert np.array_equal(d["faceoffsets"], [len0, -1, len0 + len2])
    assert d["faces"].shape == (len0 + len2,) and d["faces"][0] == shapes[2].n_faces
    assert d["faces"][len0] == shapes[0].n_faces
    assert d["points"][n0].tolist() == fr.particles.position[1].tolist()  # the sphere's centre
    # frames without particles, or with spheres only, are valid files with the same arrays
    empty, _ = poly_frame([], step=5)
    spheres, _ = poly_frame([-1], step=6)
    spheres.particles.id = np.array([4])  # the id whose particle_shape is -1
    w.write_frame(empty)
    w.write_frame(spheres)
    for k, (n_points, n_cells) in ((1, (0, 0)), (2, (1, 1))):
        path = tmp_path / f"vtk/particles_{k:06d}.vtu"
        assert piece_counts(path) == (n_points, n_cells)
        grid = read_with_vtk(path)
        assert (grid.GetNumberOfPoints(), grid.GetNumberOfCells()) == (n_points, n_cells)
        dk = read_vtu(path)
        assert set(dk["cell_data"]) == set(d["cell_data"]) and set(dk["point_data"]) == set(d["point_data"])
    assert np.array_equal(read_vtu(tmp_path / "vtk/particles_000002.vtu")["types"], [VTK_VERTEX])


def test_polyhedra_writer_validates(tmp_path: Path) -> None:
    shapes = _shapes()
    with pytest.raises(ValueError, match="together"):
        VtkSeriesWriter(tmp_path, shapes=shapes)
    with pytest.raises(ValueError, match="shape"):
        VtkSeriesWriter(tmp_path, shapes=shapes, particle_shape=np.array([0, 4]))
    fr, particle_shape = poly_frame([0, 1])
    with pytest.raises(ValueError, match="particle ids"):
        VtkSeriesWriter(tmp_path, shapes=shapes, particle_shape=particle_shape[:2]).write_frame(fr)
    with pytest.raises(ValueError, match="faces"):
        write_vtu(tmp_path / "x.vtu", np.zeros((4, 3)), [0, 1, 2, 3], [4], [VTK_POLYHEDRON])


def test_pvd_times_without_float_noise(tmp_path: Path) -> None:
    times = [k * 0.05 for k in range(9)] + [0.1 + 0.2, 1e-5 * 3, 12345.678]
    assert times[7] == 0.35000000000000003 and times[9] == 0.30000000000000004  # the noise to avoid
    nominal = [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.3, 3e-5, 12345.678]
    w = VtkSeriesWriter(tmp_path)
    for k, t in enumerate(times):
        w.write_frame(make_frame(k, 2, [], time=t))
    for kind in ("particles", "contacts"):
        text = (tmp_path / f"{kind}.pvd").read_text(encoding="utf-8")
        assert "00000000" not in text and "99999999" not in text
        assert 'timestep="0.35"' in text and 'timestep="0.3"' in text
        sets = ET.fromstring(text).findall("Collection/DataSet")
        assert [float(ds.get("timestep")) for ds in sets] == nominal
        assert [t for t, _ in read_pvd(tmp_path / f"{kind}.pvd")] == nominal
        assert [ds.get("file") for ds in sets] == [f"vtk/{kind}_{k:06d}.vtu" for k in range(len(times))]
    # the exact times stay in series.json and the files' TimeValue
    frames = json.loads((tmp_path / "vtk/series.json").read_text())["frames"]
    assert [e["time"] for e in frames] == times
    assert read_vtu(tmp_path / "vtk/particles_000007.vtu")["field_data"]["TimeValue"][0] == times[7]
    # resuming keeps the clean times
    w = VtkSeriesWriter(tmp_path, resume_after_step=7)
    w.write_frame(make_frame(8, 2, [], time=8 * 0.05))
    assert [t for t, _ in read_pvd(tmp_path / "particles.pvd")] == nominal[:9]
    assert not list(tmp_path.rglob("*.tmp*"))
