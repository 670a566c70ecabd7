"""The contact network of one frame: particles (and optionally walls) as nodes, contacts as edges.

``ContactNetwork.from_frame(frame)`` builds it from a ``Frame`` (numpy only); it exports to networkx
(``to_networkx``, needs networkx), GraphML (``write_graphml``, written directly, no networkx needed) and a CSV
edge list (``write_edges_csv``).

Nodes. A particle node is the particle id (int >= 0). A wall node (``walls=True``) uses the contact table's own
encoding ``-1 - wall_id`` (``-1`` is wall 0), so an edge is always ``(contact.i, contact.j)``. Without walls,
wall contacts are dropped from the edges (they have no second node).

Edges, one per contact, with the attributes of ``EDGE_UNITS`` (SI). The graph is undirected, but each edge keeps
``i`` and ``j``: ``normal`` points from ``i`` to ``j`` and ``force_x/y/z`` is the force on ``j`` from ``i``.
The scalar attributes are the magnitudes of ``tracdem.analysis.quantities`` (``force`` = total ``|F|``,
``traction`` = ``|F| / A``, NaN where ``A <= 0``).
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from tracdem.analysis.quantities import contact_values, load_frame, particle_rows, speeds
from tracdem.core.frame import CONTACT_KINDS, Frame

#: unit of every edge attribute
EDGE_UNITS: dict[str, str] = {
    "contact": "-",
    "i": "-",
    "j": "-",
    "kind": "-",
    "kind_name": "-",
    "triangle": "-",
    "force": "N",
    "force_normal": "N",
    "force_tangential": "N",
    "area": "m^2",
    "traction": "Pa",
    "depth": "m",
    "volume": "m^3",
    "point_x": "m",
    "point_y": "m",
    "point_z": "m",
    "normal_x": "-",
    "normal_y": "-",
    "normal_z": "-",
    "force_x": "N",
    "force_y": "N",
    "force_z": "N",
}

#: unit of every node attribute
NODE_UNITS: dict[str, str] = {
    "kind": "-",
    "x": "m",
    "y": "m",
    "z": "m",
    "radius": "m",
    "mass": "kg",
    "speed": "m/s",
    "vx": "m/s",
    "vy": "m/s",
    "vz": "m/s",
    "material": "-",
    "wall_id": "-",
}

_SCALARS = ("force", "force_normal", "force_tangential", "area", "traction", "depth", "volume")


@dataclass
class ContactNetwork:
    """Nodes and edges of one frame (see the module docstring). Arrays: ``nodes`` (N,), ``edges`` (E, 2)."""

    time: float
    step: int
    nodes: np.ndarray  # (N,) int64 node keys: particle ids, then -1 - wall_id
    node_attrs: dict[str, np.ndarray]  # name -> (N,) values (NaN where not defined, e.g. walls' radius)
    edges: np.ndarray  # (E, 2) int64 (i, j)
    edge_attrs: dict[str, np.ndarray]  # name -> (E,) values, see EDGE_UNITS
    units: dict[str, str] = field(default_factory=lambda: dict(EDGE_UNITS))

    # ------------------------------------------------------------------ building
    @classmethod
    def from_frame(
        cls, frame: Frame, *, walls: bool = True, wall_points: Any = None, kinds: Any = None
    ) -> "ContactNetwork":
        """The network of ``frame``.

        ``walls``: include wall nodes and particle-wall edges. ``wall_points``: optional (W, 3) positions of the
        wall nodes (e.g. ``Results.static["wall_point"]``), NaN otherwise. ``kinds``: optional collection of
        contact kind codes to keep (default all).
        """
        p, c = frame.particles, frame.contacts
        ci = np.asarray(c.i, dtype=np.int64)
        cj = np.asarray(c.j, dtype=np.int64)
        keep = np.ones(ci.shape[0], dtype=bool)
        if not walls:
            keep &= cj >= 0
        if kinds is not None:
            keep &= np.isin(np.asarray(c.kind), np.asarray(list(kinds)))
        idx = np.nonzero(keep)[0]

        pid = np.asarray(p.id, dtype=np.int64)
        pos = np.asarray(p.position, dtype=np.float64).reshape(-1, 3)
        vel = np.asarray(p.velocity, dtype=np.float64).reshape(-1, 3)
        wall_nodes = np.unique(cj[idx][cj[idx] < 0])[::-1] if walls else np.zeros(0, np.int64)
        nodes = np.concatenate([pid, wall_nodes])
        nw = wall_nodes.shape[0]
        nan_w = np.full(nw, np.nan)
        wp = np.full((nw, 3), np.nan)
        if wall_points is not None and nw:
            wpts = np.asarray(wall_points, dtype=np.float64).reshape(-1, 3)
            wid = -1 - wall_nodes
            ok = wid < wpts.shape[0]
            wp[ok] = wpts[wid[ok]]
        node_attrs = {
            "kind": np.array(["particle"] * len(pid) + ["wall"] * nw, dtype=object),
            "x": np.concatenate([pos[:, 0], wp[:, 0]]),
            "y": np.concatenate([pos[:, 1], wp[:, 1]]),
            "z": np.concatenate([pos[:, 2], wp[:, 2]]),
            "radius": np.concatenate([np.asarray(p.radius, np.float64), nan_w]),
            "mass": np.concatenate([np.asarray(p.mass, np.float64), nan_w]),
            "speed": np.concatenate([speeds(frame), nan_w]),
            "vx": np.concatenate([vel[:, 0], nan_w]),
            "vy": np.concatenate([vel[:, 1], nan_w]),
            "vz": np.concatenate([vel[:, 2], nan_w]),
            "material": np.concatenate([np.asarray(p.material, np.int64), np.full(nw, -1, np.int64)]),
            "wall_id": np.concatenate([np.full(len(pid), -1, np.int64), -1 - wall_nodes]),
        }
        particle_rows(frame, ci[idx])  # validates the ids
        particle_rows(frame, cj[idx][cj[idx] >= 0])
        point = np.asarray(c.point, dtype=np.float64).reshape(-1, 3)[idx]
        normal = np.asarray(c.normal, dtype=np.float64).reshape(-1, 3)[idx]
        force = np.asarray(c.force, dtype=np.float64).reshape(-1, 3)[idx]
        kind = np.asarray(c.kind, dtype=np.int64)[idx]
        edge_attrs: dict[str, np.ndarray] = {
            "contact": idx.astype(np.int64),
            "i": ci[idx],
            "j": cj[idx],
            "kind": kind,
            "kind_name": np.array([CONTACT_KINDS.get(int(k), f"kind-{int(k)}") for k in kind], dtype=object),
            # a mesh wall's triangle (its index in the cleaned mesh), -1 for particle pairs, planes and polygons
            "triangle": np.asarray(c.triangle, dtype=np.int64)[idx],
        }
        for name in _SCALARS:
            edge_attrs[name] = contact_values(frame, name)[idx]
        for a, s in enumerate("xyz"):
            edge_attrs[f"point_{s}"] = point[:, a]
        for a, s in enumerate("xyz"):
            edge_attrs[f"normal_{s}"] = normal[:, a]
        for a, s in enumerate("xyz"):
            edge_attrs[f"force_{s}"] = force[:, a]
        return cls(time=float(frame.time), step=int(frame.step), nodes=nodes, node_attrs=node_attrs,
                   edges=np.stack([ci[idx], cj[idx]], axis=1).reshape(-1, 2), edge_attrs=edge_attrs)

    # ------------------------------------------------------------------ access
    @property
    def n_nodes(self) -> int:
        return int(self.nodes.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.edges.shape[0])

    def edge_rows(self, weight: str = "force") -> list[dict[str, Any]]:
        """One dict per edge: ``source``, ``target``, ``weight`` (= attribute ``weight``) and every attribute."""
        if weight not in self.edge_attrs:
            raise ValueError(f"weight {weight!r} is not an edge attribute ({', '.join(self.edge_attrs)})")
        rows = []
        for e in range(self.n_edges):
            row: dict[str, Any] = {"source": int(self.edges[e, 0]), "target": int(self.edges[e, 1]),
                                   "weight": _py(self.edge_attrs[weight][e])}
            for name, arr in self.edge_attrs.items():
                row[name] = _py(arr[e])
            rows.append(row)
        return rows

    # ------------------------------------------------------------------ export
    def to_networkx(self, *, multigraph: bool | None = None):
        """A ``networkx.Graph`` (a ``MultiGraph`` when two contacts join the same pair of nodes, or when
        ``multigraph=True``). Graph attributes: ``time`` (s), ``step``, ``edge_units``, ``node_units``."""
        try:
            import networkx as nx
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("ContactNetwork.to_networkx() needs networkx (pip install networkx)") from exc
        pairs = {tuple(sorted(map(int, e))) for e in self.edges}
        if multigraph is None:
            multigraph = len(pairs) != self.n_edges
        if not multigraph and len(pairs) != self.n_edges:
            raise ValueError("two contacts join the same pair of nodes: use multigraph=True")
        g = nx.MultiGraph() if multigraph else nx.Graph()
        g.graph.update(time=self.time, step=self.step, edge_units=dict(self.units), node_units=dict(NODE_UNITS))
        # columns to Python values once (tolist), not value by value: 3x faster at 100k contacts
        node_cols = {name: np.asarray(arr).tolist() for name, arr in self.node_attrs.items()}
        keys = np.asarray(self.nodes).tolist()
        g.add_nodes_from((int(key), {k: col[n] for k, col in node_cols.items() if not _isnan(col[n])})
                         for n, key in enumerate(keys))
        edge_names = list(self.edge_attrs)
        edge_cols = [np.asarray(self.edge_attrs[name]).tolist() for name in edge_names]
        ends = np.asarray(self.edges, np.int64).tolist()
        g.add_edges_from((u, v, dict(zip(edge_names, vals))) for (u, v), vals in zip(ends, zip(*edge_cols)))
        return g

    def write_edges_csv(self, path: str | os.PathLike, *, weight: str = "force") -> Path:
        """CSV edge list: columns ``source``, ``target``, ``weight [unit]`` then every edge attribute, with its
        unit in brackets (``force [N]``, ``area [m^2]``, ``traction [Pa]``, ...). Floats are written with
        ``repr`` (they read back exactly); NaN is written as ``nan``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        header = ["source", "target", _col("weight", self.units.get(weight, "-"))]
        header += [_col(name, self.units.get(name, "-")) for name in self.edge_attrs]
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for row in self.edge_rows(weight):
                w.writerow([_fmt(v) for v in row.values()])
        return path

    def write_graphml(self, path: str | os.PathLike) -> Path:
        """GraphML file (readable by networkx, Gephi, Cytoscape, yEd). Each ``<key>`` has a ``<desc>`` with the
        unit, and the graph carries ``time``, ``step`` and one ``unit:<name>`` entry per edge attribute."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        lines = [
            '<?xml version="1.0" encoding="UTF-8"?>',
            '<graphml xmlns="http://graphml.graphdrawing.org/xmlns" '
            'xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
            'xsi:schemaLocation="http://graphml.graphdrawing.org/xmlns '
            'http://graphml.graphdrawing.org/xmlns/1.0/graphml.xsd">',
        ]
        graph_data = {"time": self.time, "step": self.step}
        graph_data.update({f"unit:{k}": v for k, v in self.units.items()})
        keys: list[tuple[str, str, str, str, str]] = []  # (id, for, name, type, unit)
        for name, value in graph_data.items():
            keys.append((f"g_{name}", "graph", name, _gtype(value), "-"))
        for name, arr in self.node_attrs.items():
            keys.append((f"n_{name}", "node", name, _gtype_arr(arr), NODE_UNITS.get(name, "-")))
        for name, arr in self.edge_attrs.items():
            keys.append((f"e_{name}", "edge", name, _gtype_arr(arr), self.units.get(name, "-")))
        for kid, kfor, name, typ, unit in keys:
            lines.append(f'  <key id={quoteattr(kid)} for="{kfor}" attr.name={quoteattr(name)} '
                         f'attr.type="{typ}"><desc>{escape(unit)}</desc></key>')
        lines.append('  <graph id="contacts" edgedefault="undirected">')
        for name, value in graph_data.items():
            lines.append(f'    <data key={quoteattr("g_" + name)}>{escape(_fmt(value))}</data>')
        for n, key in enumerate(self.nodes):
            lines.append(f'    <node id="{int(key)}">')
            for name, arr in self.node_attrs.items():
                v = _py(arr[n])
                if not _isnan(v):
                    lines.append(f'      <data key={quoteattr("n_" + name)}>{escape(_fmt(v))}</data>')
            lines.append("    </node>")
        for e in range(self.n_edges):
            lines.append(f'    <edge id="e{e}" source="{int(self.edges[e, 0])}" target="{int(self.edges[e, 1])}">')
            for name, arr in self.edge_attrs.items():
                v = _py(arr[e])
                if not _isnan(v):
                    lines.append(f'      <data key={quoteattr("e_" + name)}>{escape(_fmt(v))}</data>')
            lines.append("    </edge>")
        lines.append("  </graph>")
        lines.append("</graphml>")
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        return path


def contact_network(source: Any, k: int = -1, *, walls: bool = True) -> ContactNetwork:
    """The ``ContactNetwork`` of a Frame, or of frame ``k`` of a Results / results folder (wall nodes are then
    placed at ``static["wall_point"]`` when the file has it)."""
    if isinstance(source, Frame):
        return ContactNetwork.from_frame(source, walls=walls)
    if isinstance(source, (str, os.PathLike)):
        from tracdem.io.results import open_results

        with open_results(source) as res:
            return contact_network(res, k, walls=walls)
    frame = load_frame(source, k)
    wall_points = getattr(source, "static", {}).get("wall_point")
    return ContactNetwork.from_frame(frame, walls=walls, wall_points=wall_points)


# ---------------------------------------------------------------------------------------------- helpers
def _py(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    return v


def _isnan(v: Any) -> bool:
    return isinstance(v, float) and math.isnan(v)


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _col(name: str, unit: str) -> str:
    return name if unit == "-" else f"{name} [{unit}]"


def _gtype(value: Any) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, (int, np.integer)):
        return "long"
    if isinstance(value, (float, np.floating)):
        return "double"
    return "string"


def _gtype_arr(arr: np.ndarray) -> str:
    kind = np.asarray(arr).dtype.kind
    return {"b": "boolean", "i": "long", "u": "long", "f": "double"}.get(kind, "string")


__all__ = ["EDGE_UNITS", "NODE_UNITS", "ContactNetwork", "contact_network"]
