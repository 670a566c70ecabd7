"""ParaView output: one VTK XML unstructured-grid file (``.vtu``) per frame and PVD time-series collections.

Files under ``out_dir``::

    particles.pvd                 collection of the particle files, timestep = frame.time (open this one)
    contacts.pvd                  collection of the contact files
    vtk/particles_NNNNNN.vtu      NNNNNN = output frame index (0, 1, 2, ...)
    vtk/contacts_NNNNNN.vtu
    vtk/walls.vtu                 wall polygons, written once (at t = 0)
    walls.pvd, vtk/walls_NNNNNN.vtu   scenes with moving walls: the walls in their pose at each frame
    vtk/series.json               index -> (step, time) of the written frames, used to resume a series

Particles, sphere-only scenes (the writer has no ``shapes``): one point (and one ``VTK_VERTEX`` cell) per active
particle at its centre; point data ``radius``, ``velocity``, ``angular_velocity``, ``speed``, ``id``,
``material``, ``mass``, ``orientation`` (quaternion x, y, z, w).

Particles, scenes with polyhedra (``shapes`` and ``particle_shape`` given; spheres and polyhedra may be mixed,
``particle_shape[id] == -1`` marking a sphere): exactly one cell per active particle, cell ``k`` = row ``k`` of
the frame, in one unstructured grid:

- a polyhedron is one closed ``VTK_POLYHEDRON`` cell (type 42) through its vertices in the current pose
  (``connectivity`` lists its vertices, the ``faces`` / ``faceoffsets`` arrays its faces, counter-clockwise seen
  from outside);
- a sphere is one ``VTK_VERTEX`` cell (type 1) at its centre, drawn by a Glyph filter scaled by the point data
  ``radius``.

Cell data, once per particle: ``id``, ``shape`` (shape index, -1 for a sphere), ``speed``, ``velocity``,
``angular_velocity``, ``orientation`` (x, y, z, w), ``material``, ``mass``, ``radius`` (the sphere radius, or the
bounding radius of a polyhedron). Point data, for Glyph filters (glyphs take point data only): ``radius`` (the
sphere radius at a sphere's centre, 0 at polyhedron vertices, so glyphs of all points draw the spheres only),
and ``speed``, ``id``, ``material`` of the point's particle. The layout does not depend on whether a frame holds
spheres, polyhedra or both, so every frame of a series has the same arrays.

Contacts: one cell per contact, so cell data are per contact. A particle-particle contact is a 3-point polyline
from ``i``'s centre through the contact point to ``j``'s centre; a wall contact (``j < 0``, wall_id = -1 - j) is
a line from ``i``'s centre to the contact point. Cell data ``force``, ``force_normal``, ``force_tangential``,
``traction``, ``normal`` (vectors), ``traction_magnitude``, ``force_magnitude``, ``area``, ``depth``,
``volume``, ``i``, ``j``, ``kind``. Conventions as in ``tracdem.core.frame`` (force on j from i, normal from i
to j). A frame without contacts gives a valid file with 0 points and 0 cells.

Every ``.vtu`` carries field data ``TimeValue`` (s) and ``step``. The ``.vtu`` files are VTK XML (version 1.0,
raw appended binary, native byte order, UInt64 headers) written through pyevtk's ``VtkFile``: its ``openGrid``,
``openPiece``, ``openData``, ``addHeader`` (every data array, ``faces`` and ``faceoffsets`` included),
``appendHeader`` and ``save``; the array blocks themselves are numpy bytes (pyevtk's ``appendData`` takes only
1-component arrays or 3-tuples, not the 4-component quaternions). Written by hand, because pyevtk cannot:

- the ``Piece`` element of a file with 0 points or 0 cells (pyevtk's ``openPiece`` needs non-zero counts);
- the ``FieldData`` arrays' headers, which need ``NumberOfTuples`` (VTK reads a field array without it as
  empty; pyevtk's ``addHeader`` does not write it);
- the polyhedron face stream (``faces``: per cell the number of faces, then per face the number of points and
  their point ids; ``faceoffsets``: the end of each cell's part of ``faces``, -1 for other cells), which pyevtk's
  high-level ``unstructuredGridToVTK`` has no argument for; the arrays are built here and written as ordinary
  ``Cells`` arrays. This is the face layout of VTK XML files before version 2.3 (ParaView 5.13 / VTK 9.4 wrote a
  new one); current VTK and ParaView still read it, older ones read only this one.

The ``.pvd`` collections are written with pyevtk's ``VtkGroup``; their ``timestep`` attributes are the frame
times formatted with 12 significant digits (``format(t, ".12g")``: ``0.35``, not ``0.35000000000000003``).
Every file (``.vtu`` and ``.pvd``) is written to a temporary name and moved into place with ``os.replace``.
``read_vtu`` reads such a file back (for tests and quick checks without VTK).
"""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from pyevtk.vtk import (
    VtkFile,
    VtkGroup,
    VtkLine,
    VtkPolygon,
    VtkPolyLine,
    VtkUnstructuredGrid,
    VtkVertex,
    np_to_vtk,
)

from tracdem.core.frame import Frame

__all__ = ["VTK_POLYHEDRON", "VtkSeriesWriter", "format_time", "read_pvd", "read_vtu", "write_pvd", "write_vtu"]

#: VTK cell type id of a polyhedron (pyevtk has no constant for it)
VTK_POLYHEDRON = 42


def format_time(t: float) -> str:
    """A time as written to a ``.pvd``: 12 significant digits, without float noise (``0.35``, ``1e-05``)."""
    return format(float(t), ".12g")


def _as_block(arr: np.ndarray) -> tuple[np.ndarray, int]:
    """Array -> (C-contiguous native array, number of components)."""
    a = np.asarray(arr)
    if a.dtype == np.bool_:
        a = a.astype(np.uint8)
    if a.dtype.byteorder not in ("=", "|"):
        a = a.astype(a.dtype.newbyteorder("="))
    ncomp = 1 if a.ndim == 1 else int(a.shape[1])
    if a.ndim not in (1, 2):
        raise ValueError(f"VTK arrays must be (n,) or (n, k), got shape {a.shape}")
    if a.dtype.name not in np_to_vtk:
        raise TypeError(f"dtype {a.dtype} cannot be written to VTK")
    return np.ascontiguousarray(a), ncomp


def write_vtu(
    path: str | os.PathLike,
    points: np.ndarray,
    connectivity: np.ndarray,
    offsets: np.ndarray,
    cell_types: np.ndarray,
    *,
    faces: np.ndarray | None = None,
    faceoffsets: np.ndarray | None = None,
    point_data: Mapping[str, np.ndarray] | None = None,
    cell_data: Mapping[str, np.ndarray] | None = None,
    field_data: Mapping[str, np.ndarray] | None = None,
) -> Path:
    """Write an unstructured grid ``path`` (ending in ``.vtu``) atomically; zero points / cells are allowed.

    ``points`` (n, 3); ``connectivity`` the point indices of all cells concatenated; ``offsets`` (ncells,) the end
    of each cell in ``connectivity``; ``cell_types`` (ncells,) VTK type ids. Grids with ``VTK_POLYHEDRON`` cells
    also give ``faces`` (per polyhedron: number of faces, then per face its number of points and point ids) and
    ``faceoffsets`` (ncells,) (the end of each cell's entries in ``faces``, -1 for cells that are not
    polyhedra). Data arrays are (n,) or (n, k).
    """
    path = Path(path)
    if path.suffix != ".vtu":
        raise ValueError(f"{path}: expected a .vtu path")
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    conn = np.ascontiguousarray(connectivity, dtype=np.int64).reshape(-1)
    offs = np.ascontiguousarray(offsets, dtype=np.int64).reshape(-1)
    types = np.ascontiguousarray(cell_types, dtype=np.uint8).reshape(-1)
    npoints, ncells = points.shape[0], types.shape[0]
    if offs.shape[0] != ncells:
        raise ValueError("offsets and cell_types must have one entry per cell")
    cells: dict[str, np.ndarray] = {"connectivity": conn, "offsets": offs, "types": types}
    if (faces is None) != (faceoffsets is None):
        raise ValueError("faces and faceoffsets go together")
    if faces is not None:
        cells["faces"] = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1)
        cells["faceoffsets"] = np.ascontiguousarray(faceoffsets, dtype=np.int64).reshape(-1)
        if cells["faceoffsets"].shape[0] != ncells:
            raise ValueError("faceoffsets must have one entry per cell")
    elif np.any(types == VTK_POLYHEDRON):
        raise ValueError("VTK_POLYHEDRON cells need faces and faceoffsets")

    blocks: list[tuple[np.ndarray, int]] = []

    def add(w: VtkFile, name: str, arr: np.ndarray, expect: int | None) -> None:
        a, ncomp = _as_block(arr)
        if expect is not None and a.shape[0] != expect:
            raise ValueError(f"array {name!r} has {a.shape[0]} entries, expected {expect}")
        w.addHeader(name, a.dtype.name, a.shape[0], ncomp)
        blocks.append((a, ncomp))

    def add_field(w: VtkFile, name: str, arr: np.ndarray) -> None:
        # by hand: VTK needs NumberOfTuples on field arrays, which pyevtk's addHeader does not write
        a, ncomp = _as_block(np.atleast_1d(np.asarray(arr)))
        w.xml.openElement("DataArray")
        w.xml.addAttributes(Name=name, NumberOfComponents=ncomp, NumberOfTuples=a.shape[0],
                            type=np_to_vtk[a.dtype.name].name, format="appended", offset=w.offset)
        w.xml.closeElement()
        w.offset += a.nbytes + 8  # as pyevtk's addHeader: the block and its UInt64 size
        blocks.append((a, ncomp))

    tmp = path.with_name(f".{path.stem}.tmp")  # VtkFile appends ".vtu"
    w = VtkFile(str(tmp), VtkUnstructuredGrid)
    try:
        w.openGrid()
        if field_data:
            w.openData("Field")
            for name, arr in field_data.items():
                add_field(w, name, arr)
            w.closeData("Field")
        if npoints and ncells:
            w.openPiece(npoints=npoints, ncells=ncells)
        else:  # by hand: pyevtk's openPiece cannot write a zero count
            w.xml.openElement("Piece")
            w.xml.addAttributes(NumberOfPoints=npoints, NumberOfCells=ncells)
        w.openElement("Points")
        add(w, "points", points, npoints)
        w.closeElement("Points")
        w.openElement("Cells")
        for name, arr in cells.items():
            add(w, name, arr, ncells if name in ("offsets", "types", "faceoffsets") else None)
        w.closeElement("Cells")
        for kind, data, n in (("Point", point_data, npoints), ("Cell", cell_data, ncells)):
            if not data:
                continue
            scalars = next((k for k, v in data.items() if np.ndim(v) == 1), None)
            vectors = next((k for k, v in data.items() if np.ndim(v) == 2 and np.shape(v)[1] == 3), None)
            w.openData(kind, scalars=scalars, vectors=vectors)
            for name, arr in data.items():
                add(w, name, arr, n)
            w.closeData(kind)
        w.closePiece()
        w.closeGrid()
        w.openAppendedData()
        for a, ncomp in blocks:
            w.appendHeader(a.dtype.name, a.shape[0], ncomp)  # the block size
            w.xml.stream.write(a.tobytes())
        w.save()
    except BaseException:
        w.xml.stream.close()
        Path(w.getFileName()).unlink(missing_ok=True)
        raise
    os.replace(w.getFileName(), path)
    return path


def read_vtu(path: str | os.PathLike) -> dict[str, Any]:
    """Read a ``.vtu`` written by ``write_vtu`` (raw appended data) into numpy arrays.

    Returns ``{"n_points", "n_cells", "points", "connectivity", "offsets", "types", "point_data", "cell_data",
    "field_data"}``, plus ``"faces"`` and ``"faceoffsets"`` for a grid with polyhedra. The XML part is parsed
    with ``xml.etree``.
    """
    raw = Path(path).read_bytes()
    start = raw.find(b"<AppendedData")
    if start < 0:
        root = ET.fromstring(raw)
        data = b""
    else:
        root = ET.fromstring(raw[:start] + b"</VTKFile>")
        data = raw[raw.index(b"_", start) + 1 :]
    byte_order = "<" if root.get("byte_order", "LittleEndian") == "LittleEndian" else ">"
    header_dtype = np.dtype(byte_order + ("u8" if root.get("header_type") == "UInt64" else "u4"))
    vtk_to_np = {t.name: name for name, t in np_to_vtk.items()}

    def array(el: ET.Element) -> np.ndarray:
        dtype = np.dtype(vtk_to_np[el.get("type")]).newbyteorder(byte_order)
        ncomp = int(el.get("NumberOfComponents", "1"))
        if el.get("format") == "appended":
            off = int(el.get("offset"))
            nbytes = int(np.frombuffer(data, header_dtype, count=1, offset=off)[0])
            a = np.frombuffer(data, dtype, count=nbytes // dtype.itemsize, offset=off + header_dtype.itemsize)
        else:
            a = np.array((el.text or "").split(), dtype=dtype)
        a = a.astype(dtype.newbyteorder("="))
        return a.reshape(-1, ncomp) if ncomp > 1 else a

    grid = root.find("UnstructuredGrid")
    piece = grid.find("Piece")
    out: dict[str, Any] = {
        "n_points": int(piece.get("NumberOfPoints")),
        "n_cells": int(piece.get("NumberOfCells")),
        "points": array(piece.find("Points/DataArray")).reshape(-1, 3),
    }
    for el in piece.findall("Cells/DataArray"):
        out[el.get("Name")] = array(el)
    for key, tag, parent in (
        ("point_data", "PointData", piece),
        ("cell_data", "CellData", piece),
        ("field_data", "FieldData", grid),
    ):
        node = parent.find(tag)
        out[key] = {} if node is None else {el.get("Name"): array(el) for el in node.findall("DataArray")}
    return out


def write_pvd(path: str | os.PathLike, entries: Sequence[tuple[float, str]]) -> None:
    """Write a PVD collection ``path`` listing ``(time, file)`` pairs (file relative to the pvd), atomically.

    Written with pyevtk's ``VtkGroup``; times are formatted by ``format_time``."""
    path = Path(path)
    if path.suffix != ".pvd":
        raise ValueError(f"{path}: expected a .pvd path")
    tmp = path.with_name(f".{path.stem}.tmp")  # VtkGroup appends ".pvd"
    group = VtkGroup(str(tmp))
    try:
        for time, file in entries:
            group.addFile(str(path.parent / file), format_time(time))
        group.save()
    except BaseException:
        group.xml.stream.close()
        tmp.with_name(tmp.name + ".pvd").unlink(missing_ok=True)
        raise
    os.replace(tmp.with_name(tmp.name + ".pvd"), path)


def read_pvd(path: str | os.PathLike) -> list[tuple[float, str]]:
    """``(timestep, file)`` of every DataSet of a PVD collection."""
    root = ET.parse(path).getroot()
    return [(float(ds.get("timestep")), ds.get("file")) for ds in root.iter("DataSet")]


def _walls_arrays(walls: Sequence[np.ndarray]) -> tuple[np.ndarray, ...]:
    polys = [np.asarray(w, dtype=np.float64).reshape(-1, 3) for w in walls]
    for k, poly in enumerate(polys):
        if poly.shape[0] < 3:
            raise ValueError(f"wall polygon {k} has {poly.shape[0]} vertices, needs >= 3")
    points = np.concatenate(polys) if polys else np.zeros((0, 3))
    counts = np.array([p.shape[0] for p in polys], dtype=np.int64)
    conn = np.arange(points.shape[0], dtype=np.int64)
    offsets = np.cumsum(counts)
    types = np.full(len(polys), VtkPolygon.tid, dtype=np.uint8)
    return points, conn, offsets, types


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (k, 3) by unit quaternions ``q`` (k, 4), (x, y, z, w), row by row."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    u, w = q[:, :3], q[:, 3:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


class _ShapeTable:
    """The body-frame shapes flattened for vectorised grid building: vertices and face streams of all shapes."""

    def __init__(self, shapes: Sequence) -> None:
        verts, streams, is_vertex = [], [], []
        for shape in shapes:
            verts.append(np.asarray(shape.vertices, np.float64).reshape(-1, 3))
            s, m = [len(shape.faces)], [0]
            for face in shape.faces:
                s += [len(face), *(int(v) for v in face)]
                m += [0] + [1] * len(face)
            streams.append(np.asarray(s, np.int64))
            is_vertex.append(np.asarray(m, np.int64))
        self.n_shapes = len(verts)
        if not verts:  # no shapes (every particle a sphere): one empty entry keeps the lookups in range
            verts, streams, is_vertex = [np.zeros((0, 3))], [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
        self.n_vertices = np.array([v.shape[0] for v in verts], np.int64)
        self.vertex_start = np.concatenate([[0], np.cumsum(self.n_vertices)]).astype(np.int64)
        self.vertices = np.concatenate(verts)
        self.stream_len = np.array([s.shape[0] for s in streams], np.int64)
        self.stream_start = np.concatenate([[0], np.cumsum(self.stream_len)]).astype(np.int64)
        self.stream = np.concatenate(streams)
        self.stream_is_vertex = np.concatenate(is_vertex)


def _ragged(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For blocks of ``counts`` entries: the block of every entry and its index inside the block."""
    counts = np.asarray(counts, np.int64)
    block = np.repeat(np.arange(counts.shape[0], dtype=np.int64), counts)
    local = np.arange(block.shape[0], dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
    return block, local


class VtkSeriesWriter:
    """Writes the ParaView series (see the module docstring) into ``out_dir``.

    ``resume_after_step``: continue an existing series, keeping the frames with ``step <= resume_after_step``
    (known from ``vtk/series.json``) and deleting the files of the later ones. Without it a new series starts
    at index 0 (files of an older series in the same folder are overwritten or left unlisted).
    """

    def __init__(self, out_dir: str | os.PathLike, *, resume_after_step: int | None = None,
                 shapes: Sequence | None = None, particle_shape: np.ndarray | None = None) -> None:
        """``shapes`` (body-frame ``ConvexPolyhedron`` objects) with ``particle_shape`` (shape index per particle
        id, -1 for a sphere) make the particle files polyhedron grids: one ``VTK_POLYHEDRON`` cell per polyhedron
        in its current pose and one ``VTK_VERTEX`` cell per sphere, the particle data as cell data (see the module
        docstring)."""
        if (shapes is None) != (particle_shape is None):
            raise ValueError("shapes and particle_shape go together")
        self._shapes = None if shapes is None else _ShapeTable(list(shapes))
        self._particle_shape = None if particle_shape is None else np.asarray(particle_shape, np.int64).reshape(-1)
        if self._shapes is not None and np.any(self._particle_shape >= self._shapes.n_shapes):
            raise ValueError(f"particle_shape refers to a shape >= the {self._shapes.n_shapes} shapes given")
        self.out_dir = Path(out_dir)
        self.vtk_dir = self.out_dir / "vtk"
        self.vtk_dir.mkdir(parents=True, exist_ok=True)
        self._entries: list[dict[str, Any]] = []  # {"index", "step", "time"}
        self._walls_written = False
        series = self.vtk_dir / "series.json"
        if resume_after_step is not None and series.exists():
            old = json.loads(series.read_text(encoding="utf-8"))
            for e in old.get("frames", []):
                if e["step"] <= resume_after_step and len(self._entries) == e["index"]:
                    self._entries.append(e)
                else:
                    for kind in ("particles", "contacts"):
                        (self.vtk_dir / f"{kind}_{e['index']:06d}.vtu").unlink(missing_ok=True)
            self._walls_written = (self.vtk_dir / "walls.vtu").exists()
            self._write_index()

    @property
    def n_frames(self) -> int:
        return len(self._entries)

    # ------------------------------------------------------------------ walls
    def write_walls(self, walls: Sequence[np.ndarray]) -> Path:
        """Write ``vtk/walls.vtu``: one polygon cell per wall ((k, 3) vertices, in order), cell data wall_id."""
        points, conn, offsets, types = _walls_arrays(walls)
        path = write_vtu(
            self.vtk_dir / "walls.vtu",
            points,
            conn,
            offsets,
            types,
            cell_data={"wall_id": np.arange(len(types), dtype=np.int64)},
        )
        self._walls_written = True
        return path

    # ------------------------------------------------------------------ frames
    def write_frame(self, frame: Frame, walls: Sequence[np.ndarray] | None = None,
                    moving_walls: Sequence[np.ndarray] | None = None) -> None:
        """Write the particle and contact files of ``frame`` and update the PVD collections; ``moving_walls``
        (every wall's polygons at the frame's time) adds the frame's ``walls_NNNNNN.vtu`` to ``walls.pvd``."""
        if walls is not None and not self._walls_written:
            self.write_walls(walls)
        index = len(self._entries)
        if moving_walls is not None:
            points, conn, offsets, types = _walls_arrays(moving_walls)
            write_vtu(self.vtk_dir / f"walls_{index:06d}.vtu", points, conn, offsets, types,
                      cell_data={"polygon": np.arange(len(types), dtype=np.int64)},
                      field_data={"TimeValue": np.array([frame.time], np.float64),
                                  "step": np.array([frame.step], np.int64)})
            self._moving = True
        field = {"TimeValue": np.array([frame.time], np.float64), "step": np.array([frame.step], np.int64)}
        if self._shapes is not None:
            self._write_polyhedra(self.vtk_dir / f"particles_{index:06d}.vtu", frame, field)
        else:
            self._write_particles(self.vtk_dir / f"particles_{index:06d}.vtu", frame, field)
        self._write_contacts(self.vtk_dir / f"contacts_{index:06d}.vtu", frame, field)
        self._entries.append({"index": index, "step": int(frame.step), "time": float(frame.time)})
        self._write_index()

    def _write_index(self) -> None:
        kinds = ("particles", "contacts") + (("walls",) if getattr(self, "_moving", False) else ())
        for kind in kinds:
            write_pvd(
                self.out_dir / f"{kind}.pvd",
                [(e["time"], f"vtk/{kind}_{e['index']:06d}.vtu") for e in self._entries],
            )
        series = self.vtk_dir / "series.json"
        tmp = series.with_name(".series.json.tmp")
        tmp.write_text(json.dumps({"frames": self._entries}, indent=1), encoding="utf-8")
        os.replace(tmp, series)

    @staticmethod
    def _write_particles(path: Path, frame: Frame, field: Mapping[str, np.ndarray]) -> None:
        p = frame.particles
        n = len(p)
        vel = np.asarray(p.velocity, np.float64).reshape(n, 3)
        write_vtu(
            path,
            np.asarray(p.position, np.float64).reshape(n, 3),
            np.arange(n, dtype=np.int64),
            np.arange(1, n + 1, dtype=np.int64),
            np.full(n, VtkVertex.tid, dtype=np.uint8),
            point_data={
                "radius": np.asarray(p.radius, np.float64),
                "velocity": vel,
                "angular_velocity": np.asarray(p.angular_velocity, np.float64).reshape(n, 3),
                "speed": np.linalg.norm(vel, axis=1),
                "id": np.asarray(p.id, np.int64),
                "material": np.asarray(p.material, np.int32),
                "mass": np.asarray(p.mass, np.float64),
                "orientation": np.asarray(p.orientation, np.float64).reshape(n, 4),
            },
            field_data=field,
        )

    def _write_polyhedra(self, path: Path, frame: Frame, field: Mapping[str, np.ndarray]) -> None:
        """One VTK_POLYHEDRON cell per polyhedron, one VTK_VERTEX cell per sphere; cell k = frame row k."""
        tab = self._shapes
        p = frame.particles
        n = len(p)
        ids = np.asarray(p.id, np.int64).reshape(n)
        if n and (ids.min() < 0 or ids.max() >= self._particle_shape.shape[0]):
            raise ValueError(f"particle ids must lie in 0..{self._particle_shape.shape[0] - 1} (particle_shape)")
        shape = self._particle_shape[ids]
        poly = shape >= 0
        sh = np.where(poly, shape, 0)
        pos = np.asarray(p.position, np.float64).reshape(n, 3)
        quat = np.asarray(p.orientation, np.float64).reshape(n, 4)
        radius = np.asarray(p.radius, np.float64).reshape(n)
        vel = np.asarray(p.velocity, np.float64).reshape(n, 3)
        speed = np.linalg.norm(vel, axis=1)
        material = np.asarray(p.material, np.int32).reshape(n)

        # points: a polyhedron's vertices in the current pose, a sphere's centre
        n_pts = np.where(poly, tab.n_vertices[sh], 1).astype(np.int64)
        pt_end = np.cumsum(n_pts).astype(np.int64)
        pt_start = pt_end - n_pts
        row, local = _ragged(n_pts)
        points = pos[row].copy()
        vp = poly[row]
        if np.any(vp):
            body = tab.vertices[tab.vertex_start[sh[row[vp]]] + local[vp]]
            points[vp] += _rotate(quat[row[vp]], body)
        # every cell lists its own points, consecutively
        connectivity = np.arange(points.shape[0], dtype=np.int64)
        # face streams of the polyhedra, their vertex ids shifted to the particle's first point
        n_face = np.where(poly, tab.stream_len[sh], 0).astype(np.int64)
        frow, flocal = _ragged(n_face)
        src = tab.stream_start[sh[frow]] + flocal
        faces = tab.stream[src] + tab.stream_is_vertex[src] * pt_start[frow]
        faceoffsets = np.where(poly, np.cumsum(n_face), -1).astype(np.int64)
        types = np.where(poly, VTK_POLYHEDRON, VtkVertex.tid).astype(np.uint8)
        write_vtu(
            path, points, connectivity, pt_end, types, faces=faces, faceoffsets=faceoffsets,
            point_data={
                "radius": np.where(poly, 0.0, radius)[row],
                "speed": speed[row],
                "id": ids[row],
                "material": material[row],
            },
            cell_data={
                "id": ids,
                "shape": shape.astype(np.int32),
                "speed": speed,
                "velocity": vel,
                "angular_velocity": np.asarray(p.angular_velocity, np.float64).reshape(n, 3),
                "orientation": quat,
                "material": material,
                "mass": np.asarray(p.mass, np.float64).reshape(n),
                "radius": radius,
            },
            field_data=field,
        )

    @staticmethod
    def _write_contacts(path: Path, frame: Frame, field: Mapping[str, np.ndarray]) -> None:
        p, c = frame.particles, frame.contacts
        m = len(c)
        ids = np.asarray(p.id, np.int64)
        pos = np.asarray(p.position, np.float64).reshape(-1, 3)
        ci = np.asarray(c.i, np.int64)
        cj = np.asarray(c.j, np.int64)
        wall = cj < 0
        # centre of every contact body, looked up by particle id
        lut = np.full(int(max(ids.max(initial=-1), ci.max(initial=-1), cj.max(initial=-1))) + 1, -1, np.int64)
        lut[ids] = np.arange(ids.shape[0])
        row_i = lut[ci]
        row_j = np.where(wall, 0, lut[np.where(wall, 0, cj)])
        if m and (np.any(row_i < 0) or np.any(row_j[~wall] < 0)):
            raise ValueError("a contact refers to a particle that is not in the frame")
        npts = np.where(wall, 2, 3)
        ends = np.cumsum(npts).astype(np.int64)
        starts = ends - npts
        total = int(ends[-1]) if m else 0
        points = np.empty((total, 3), np.float64)
        points[starts] = pos[row_i]
        points[starts + 1] = np.asarray(c.point, np.float64).reshape(m, 3)
        pp = ~wall
        points[starts[pp] + 2] = pos[row_j[pp]]
        types = np.where(wall, VtkLine.tid, VtkPolyLine.tid).astype(np.uint8)
        force = np.asarray(c.force, np.float64).reshape(m, 3)
        write_vtu(
            path,
            points,
            np.arange(total, dtype=np.int64),
            ends,
            types,
            cell_data={
                "traction_magnitude": np.asarray(c.traction_magnitude, np.float64),
                "force": force,
                "force_normal": np.asarray(c.force_normal, np.float64).reshape(m, 3),
                "force_tangential": np.asarray(c.force_tangential, np.float64).reshape(m, 3),
                "traction": np.asarray(c.traction, np.float64).reshape(m, 3),
                "normal": np.asarray(c.normal, np.float64).reshape(m, 3),
                "force_magnitude": np.linalg.norm(force, axis=1),
                "area": np.asarray(c.area, np.float64),
                "depth": np.asarray(c.depth, np.float64),
                "volume": np.asarray(c.volume, np.float64),
                "i": ci,
                "j": cj,
                "kind": np.asarray(c.kind, np.int8),
            },
            field_data=field,
        )

    def close(self) -> None:
        """Nothing is held open; present for symmetry with ``ResultsWriter``."""

    def __enter__(self) -> "VtkSeriesWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
