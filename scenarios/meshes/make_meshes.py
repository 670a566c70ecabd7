"""Write the example wall meshes next to this script (or into the folder given as the first argument):

    python scenarios/meshes/make_meshes.py [OUT_DIR]

Every mesh has its triangles' normals (right-hand rule over the vertex order) pointing to the particles'
side, i.e. into the container; tracdem.walls.load_mesh keeps that orientation (the generated meshes load
with nothing flipped). The output is deterministic (same bytes on every run); trimesh writes the files.

* ``drum-lifters.stl`` (binary STL, metres, 288 triangles): a closed rotating drum for particles inside.
  Axis z, z from 0 to 0.05 m; the wall is a 48-sided prism with its vertices on the radius 0.1 m; both end
  caps (z = 0 and z = 0.05) are included. Six lifters, 60 degrees apart, each a rectangular bar centred on a
  wall facet (the first facet spans angles 0..7.5 degrees), 5 mm wide, 10 mm high (inward, perpendicular to
  the facet), along the full length. The surface is the boundary of the drum's cross-section (48-gon less the
  six lifters) extruded along z: closed (watertight) and consistently oriented, normals inward.
* ``hopper.stl`` (binary STL, MILLIMETRES: load with ``scale=0.001``; 1,792 triangles): axis z, a conical
  hopper from the outlet circle (diameter 30 mm) at z = 0, half-angle 30 degrees from the axis, up to the
  diameter 150 mm (z = 103.92 mm), then a vertical cylindrical bin of diameter 150 mm and height 100 mm; open
  top and open outlet; 64 segments around (vertices on the circles), 8 rings on the cone and 6 on the bin;
  normals inward (toward the axis).
* ``hopper-D24.stl``, ``hopper-D36.stl`` (binary STL, millimetres, 1,792 triangles each): the same hopper with
  outlet diameters 24 mm and 36 mm, the same half-angle (30 degrees), top diameter (150 mm), bin (100 mm high)
  and tessellation; the cone is 109.12 mm and 98.73 mm high (``hopper.stl``: 103.92 mm), so the bin starts
  there. For the Beverloo fit of ``docs/make_walls_figures.py`` (``hopper.stl`` is the 30 mm one).
* ``hopper-fine.stl`` (binary STL, millimetres, 99,840 triangles, 5.0 MB): the same hopper with 256
  segments, 104 rings on the cone and 91 on the bin (for benchmarks).
* ``chute.obj`` (OBJ, metres, 32 triangles): an inclined chute: a flat floor 0.5 m long and 0.1 m wide
  (y from -0.05 to 0.05), inclined 30 degrees downward along +x, from x = 0, z = 0.25 to x = 0.433, z = 0;
  two side walls (y = -0.05 and y = 0.05) 0.05 m high, perpendicular to the floor; the floor is 4 x 2 quads,
  each wall 4 quads, two triangles each; normals into the trough (floor up, walls toward y = 0).
* ``box-10.stl`` (ASCII STL, metres, 10 triangles): an open-top box [0, 0.02] x [0, 0.02] x [0, 0.04],
  z up: the bottom and four sides, two triangles each, normals inward.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def _oriented(vertices: np.ndarray, faces: list, inward) -> np.ndarray:
    """Faces as an int64 array, each (a, b, c) turned so that its normal agrees with ``inward(centroid)``
    (a direction toward the particles' side)."""
    f = np.asarray(faces, dtype=np.int64)
    p = vertices[f]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    want = np.array([inward(c) for c in p.mean(axis=1)])
    flip = np.einsum("ij,ij->i", n, want) < 0.0
    f[flip] = f[flip][:, [0, 2, 1]]
    return f


def drum(radius=0.1, length=0.05, segments=48, lifters=6, width=0.005, height=0.010):
    """(vertices, faces) of the closed drum with lifters (metres), normals inward."""
    step = 2.0 * math.pi / segments
    every = segments // lifters
    poly: list[np.ndarray] = []  # the cross-section's boundary, counter-clockwise
    corner = []  # index in poly of each 48-gon corner
    lifter = {}  # facet -> indices in poly of (foot_l, in_l, in_r, foot_r)
    for i in range(segments):
        corner.append(len(poly))
        poly.append(np.array([radius * math.cos(i * step), radius * math.sin(i * step)]))
        if i % every == 0:
            phi = (i + 0.5) * step
            u = np.array([math.cos(phi), math.sin(phi)])  # outward facet normal
            t = np.array([-math.sin(phi), math.cos(phi)])  # counter-clockwise tangent
            mid = radius * math.cos(step / 2) * u  # the facet's midpoint
            foot_l, foot_r = mid - 0.5 * width * t, mid + 0.5 * width * t
            lifter[i] = tuple(range(len(poly), len(poly) + 4))
            poly.extend([foot_l, foot_l - height * u, foot_r - height * u, foot_r])
    n_poly = len(poly)
    c = n_poly  # the centre of the cap
    tri2d = []  # cap triangles, counter-clockwise seen from +z
    for i in range(segments):
        p, q = corner[i], corner[(i + 1) % segments]
        if i not in lifter:
            tri2d.append((c, p, q))
            continue
        fl, il, ir, fr = lifter[i]
        tri2d += [(c, p, il), (p, fl, il), (c, il, ir), (ir, fr, q), (c, ir, q)]
    xy = np.array(poly)
    # check: the cap triangles are counter-clockwise and tile the cross-section
    pts = np.vstack([xy, [0.0, 0.0]])
    idx = np.array(tri2d)
    e1, e2 = pts[idx[:, 1]] - pts[idx[:, 0]], pts[idx[:, 2]] - pts[idx[:, 0]]
    signed = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    assert np.all(signed > 0.0)
    shoelace = 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])
    assert abs(signed.sum() - shoelace) < 1e-15

    # vertices: ring at z=0 (0..n-1), ring at z=length (n..2n-1), centres (2n, 2n+1)
    v = np.vstack([np.c_[xy, np.zeros(n_poly)], np.c_[xy, np.full(n_poly, length)],
                   [[0.0, 0.0, 0.0], [0.0, 0.0, length]]])
    bottom = np.where(idx == c, 2 * n_poly, idx)  # z = 0: counter-clockwise seen from +z: normal +z (inward)
    top = np.where(idx == c, 2 * n_poly + 1, idx + n_poly)[:, [0, 2, 1]]  # z = length: reversed: normal -z
    faces = [tuple(r) for r in bottom.tolist() + top.tolist()]
    for j in range(n_poly):
        k = (j + 1) % n_poly
        # the wall quad (j, k) at z = 0 and z = length; normal to the left of the boundary (inside)
        faces.append((j, j + n_poly, k + n_poly))
        faces.append((j, k + n_poly, k))
    f = np.asarray(faces, dtype=np.int64)
    p = v[f]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    signed_volume = np.einsum("ij,ij->i", p[:, 0], n).sum() / 6.0
    assert signed_volume < 0.0 and abs(-signed_volume - shoelace * length) < 1e-15
    return v, f


def hopper(segments=64, cone_rings=8, bin_rings=6, outlet_d=30.0, top_d=150.0, half_angle=30.0,
           bin_height=100.0):
    """(vertices, faces) of the hopper and bin (millimetres), open at both ends, normals toward the axis."""
    r0, r1 = 0.5 * outlet_d, 0.5 * top_d
    h_cone = (r1 - r0) / math.tan(math.radians(half_angle))
    z = np.r_[np.linspace(0.0, h_cone, cone_rings + 1), h_cone + np.linspace(0.0, bin_height, bin_rings + 1)[1:]]
    r = np.r_[np.linspace(r0, r1, cone_rings + 1), np.full(bin_rings, r1)]
    ang = 2.0 * math.pi * np.arange(segments) / segments
    c, s = np.cos(ang), np.sin(ang)
    v = np.stack([np.outer(r, c), np.outer(r, s), np.repeat(z[:, None], segments, axis=1)], axis=-1)
    v = v.reshape(-1, 3)
    rings = len(z)
    j, i = np.meshgrid(np.arange(rings - 1), np.arange(segments), indexing="ij")
    j, i = j.reshape(-1), i.reshape(-1)
    ip = (i + 1) % segments
    a, b = j * segments + i, j * segments + ip  # lower ring
    cc, d = (j + 1) * segments + ip, (j + 1) * segments + i  # upper ring
    # (a, cc, b) and (a, d, cc): normals toward the axis
    f = np.stack([np.stack([a, cc, b], 1), np.stack([a, d, cc], 1)], axis=1).reshape(-1, 3)
    f = _oriented(v, f.tolist(), lambda p: np.array([-p[0], -p[1], 0.0]))
    return v, f


def chute(length=0.5, width=0.1, wall=0.05, incline=30.0, top=0.25, nx=4, ny=2):
    """(vertices, faces) of the inclined chute (metres), normals into the trough."""
    xs = np.linspace(0.0, length, nx + 1)
    ys = np.linspace(-0.5 * width, 0.5 * width, ny + 1)
    local = [(x, y, 0.0) for x in xs for y in ys]  # floor grid, index ix * (ny + 1) + iy
    fl = lambda ix, iy: ix * (ny + 1) + iy  # noqa: E731
    faces = []
    for ix in range(nx):
        for iy in range(ny):
            faces += [(fl(ix, iy), fl(ix + 1, iy), fl(ix + 1, iy + 1)), (fl(ix, iy), fl(ix + 1, iy + 1), fl(ix, iy + 1))]
    walls = []
    for iy, side in ((0, +1.0), (ny, -1.0)):
        top_ids = []
        for x in xs:
            top_ids.append(len(local))
            local.append((x, ys[iy], wall))
        for ix in range(nx):
            q = (fl(ix, iy), fl(ix + 1, iy), top_ids[ix + 1], top_ids[ix])
            walls.append((q, side))
    lv = np.array(local)
    inward = {}
    for q, side in walls:
        faces += [(q[0], q[1], q[2]), (q[0], q[2], q[3])]
        inward[len(faces) - 2] = inward[len(faces) - 1] = np.array([0.0, side, 0.0])
    want = [inward.get(k, np.array([0.0, 0.0, 1.0])) for k in range(len(faces))]
    f = np.asarray(faces, dtype=np.int64)
    p = lv[f]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    flip = np.einsum("ij,ij->i", n, np.array(want)) < 0.0
    f[flip] = f[flip][:, [0, 2, 1]]
    # incline: rotate about y so that +x goes down by `incline` degrees, then lift the start to z = top
    al = math.radians(incline)
    ca, sa = math.cos(al), math.sin(al)
    x = lv[:, 0] * ca + lv[:, 2] * sa
    zz = -lv[:, 0] * sa + lv[:, 2] * ca + top
    v = np.c_[x, lv[:, 1], zz] + 0.0
    v[np.abs(v) < 1e-12] = 0.0  # the floor's end at z = 0 (rounding of sin 30 degrees)
    return v, f


def box(lx=0.02, ly=0.02, lz=0.04):
    """(vertices, faces) of the open-top box (metres), 10 triangles, normals inward."""
    v = np.array([[x, y, z] for z in (0.0, lz) for y in (0.0, ly) for x in (0.0, lx)])
    # corner index = x + 2 y + 4 z
    quads = [(0, 1, 3, 2),  # bottom z = 0
             (0, 2, 6, 4),  # x = 0
             (1, 3, 7, 5),  # x = lx
             (0, 1, 5, 4),  # y = 0
             (2, 3, 7, 6)]  # y = ly
    faces = []
    for q in quads:
        faces += [(q[0], q[1], q[2]), (q[0], q[2], q[3])]
    centre = np.array([0.5 * lx, 0.5 * ly, 0.5 * lz])
    return v, _oriented(v, faces, lambda p: centre - p)


def main(out_dir=None) -> dict[str, Path]:
    """Write the seven meshes into ``out_dir`` (default: this script's folder); returns name -> path."""
    import trimesh

    out = Path(out_dir) if out_dir is not None else HERE
    out.mkdir(parents=True, exist_ok=True)

    def write(name, v, f, file_type, **kw):
        mesh = trimesh.Trimesh(vertices=v, faces=f, process=False, validate=False)
        data = mesh.export(file_type=file_type, **kw)
        path = out / name
        path.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8"))
        return path

    written = {
        "drum-lifters.stl": write("drum-lifters.stl", *drum(), "stl"),
        "hopper.stl": write("hopper.stl", *hopper(), "stl"),
        "hopper-D24.stl": write("hopper-D24.stl", *hopper(outlet_d=24.0), "stl"),
        "hopper-D36.stl": write("hopper-D36.stl", *hopper(outlet_d=36.0), "stl"),
        "hopper-fine.stl": write("hopper-fine.stl", *hopper(segments=256, cone_rings=104, bin_rings=91), "stl"),
        "chute.obj": write("chute.obj", *chute(), "obj", include_normals=False, include_color=False,
                           include_texture=False, digits=20,
                           header="tracdem scenarios/meshes/make_meshes.py: inclined chute, metres"),
        "box-10.stl": write("box-10.stl", *box(), "stl_ascii"),
    }
    return written


if __name__ == "__main__":
    for name, path in main(sys.argv[1] if len(sys.argv) > 1 else None).items():
        print(f"{path} ({path.stat().st_size} bytes)")
