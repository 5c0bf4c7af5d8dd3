"""Seams (issue 15): sewing pattern panels together, then welding them into one mesh.

A seam is two equally long lists of vertex indices of one cloth, ``(side_a, side_b)``: vertex
``side_a[k]`` is sewn to ``side_b[k]``.  The sides are boundary polylines (or single boundary
vertices) of the same or of different panels (connected components of the cloth's mesh).  While a
seam is open, each of its pairs is a zero-length spring inside the implicit step (the engine's
``SeamSprings``); once every pair of the seam is within the weld distance, the seam is welded: its
pairs become one vertex each (``weld``) and the simulation continues on the merged mesh.

The merged rest shape (``WeldedMesh``): every triangle keeps its own pattern triangle (the
membrane's rest), so welding never stretches anything.  Where the welded panels can be laid out
flat together (each panel placed rigidly against the one it is sewn to, the panels' seam graph a
tree and the placed seam vertices coinciding), that joint layout is the rest shape for bending
too, so a flat sewn pair of squares is exactly a single flat sheet.  Where they cannot (a skirt's
two panels sewn at both sides close a loop), bending is measured against a flat rest shape with
its stencils on the sewn placement at the moment of welding: the pattern is flat, so no rest
curvature, and the stencils need only a local parametrization of each 1-ring across the seam.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _edge_faces(triangles: np.ndarray) -> dict:
    """Undirected edge -> list of (triangle, directed (a, b) as wound in it)."""
    out: dict = {}
    for f, tri in enumerate(triangles.tolist()):
        for k in range(3):
            a, b = tri[k], tri[(k + 1) % 3]
            out.setdefault((min(a, b), max(a, b)), []).append((f, (a, b)))
    return out


def boundary_vertices(triangles: np.ndarray, num_vertices: int) -> np.ndarray:
    """Mask of the vertices on a boundary edge (an edge of one triangle)."""
    mask = np.zeros(num_vertices, dtype=bool)
    for (a, b), faces in _edge_faces(triangles).items():
        if len(faces) == 1:
            mask[a] = mask[b] = True
    return mask


def _class_roots(num_vertices: int, pairs) -> np.ndarray:
    """Union-find over the (u, v) pairs: each vertex's class root, the smallest index of its class."""
    parent = np.arange(num_vertices)

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for u, v in pairs:
        ru, rv = find(u), find(v)
        if ru != rv:
            parent[max(ru, rv)] = min(ru, rv)
    return np.array([find(i) for i in range(num_vertices)], dtype=np.int64)


def panels(triangles: np.ndarray, num_vertices: int) -> np.ndarray:
    """Panel (connected component over the triangles) of each vertex; unused vertices get their own."""
    edges = [pair for a, b, c in triangles.tolist() for pair in ((a, b), (b, c))]
    _, labels = np.unique(_class_roots(num_vertices, edges), return_inverse=True)
    return labels


def check_seams(cloth_name: str, seams, vertices: np.ndarray, triangles: np.ndarray) -> list[np.ndarray]:
    """The seams as (k, 2) int arrays of (a, b) pairs, or ValueError/TypeError saying what is wrong
    with them and how to fix it: sides of unequal length, indices out of range, interior vertices,
    a vertex sewn to itself or twice to the same partner, two vertices of one triangle, or panels
    whose normals disagree across the seam (their windings would make the welded mesh fold back)."""
    label = f"cloth '{cloth_name}'"
    n = len(vertices)
    if seams is None:
        return []
    if isinstance(seams, np.ndarray) or not hasattr(seams, "__iter__"):
        raise TypeError(f"{label}: seams must be a list of (indices_a, indices_b) pairs of index lists, "
                        f"e.g. seams=[([0, 1, 2], [9, 10, 11])]")
    out = []
    boundary = boundary_vertices(triangles, n)
    edges = _edge_faces(triangles)
    triangles_of: dict = {}
    for t in triangles.tolist():
        for v in t:
            triangles_of.setdefault(v, []).append(t)
    seen: dict = {}
    for s, seam in enumerate(seams):
        try:
            side_a, side_b = seam
        except (TypeError, ValueError):
            raise TypeError(f"{label}: seam {s} must be a pair (indices_a, indices_b) of index lists") from None
        sides = []
        for name, side in (("a", side_a), ("b", side_b)):
            array = np.atleast_1d(np.asarray(side))
            if array.size and not np.issubdtype(array.dtype, np.integer):
                raise TypeError(f"{label}: seam {s} side {name} must hold integer vertex indices; got dtype {array.dtype}")
            if array.ndim != 1:
                raise ValueError(f"{label}: seam {s} side {name} must be a flat list of vertex indices; "
                                 f"got shape {array.shape}")
            sides.append(array.astype(np.int64))
        a, b = sides
        if len(a) == 0:
            raise ValueError(f"{label}: seam {s} is empty: give each side at least one vertex")
        if len(a) != len(b):
            raise ValueError(f"{label}: seam {s} has {len(a)} vertices on side a but {len(b)} on side b: sew "
                             "sides of equal vertex count (resample one of the two edges, or list the pairs "
                             "explicitly)")
        for name, side in (("a", a), ("b", b)):
            bad = side[(side < 0) | (side >= n)]
            if len(bad):
                raise ValueError(f"{label}: seam {s} side {name} names vertex {int(bad[0])}, which is out of range "
                                 f"[0, {n}): sew existing vertices only")
            inner = side[~boundary[side]]
            if len(inner):
                raise ValueError(f"{label}: seam {s} side {name} names vertex {int(inner[0])}, which is not on a "
                                 "boundary edge of the mesh: seams join panel edges; sew boundary vertices only")
        for name, side in (("a", a), ("b", b)):
            values, counts = np.unique(side, return_counts=True)
            if (counts > 1).any():
                raise ValueError(f"{label}: seam {s} side {name} lists vertex {int(values[counts > 1][0])} twice: "
                                 "each side of a seam names a vertex once")
        for k, (u, v) in enumerate(zip(a.tolist(), b.tolist())):
            if u == v:
                raise ValueError(f"{label}: seam {s} pair {k} joins vertex {u} to itself: sew two different vertices")
            key = (min(u, v), max(u, v))
            if key in seen:
                raise ValueError(f"{label}: seam {s} pair {k} sews vertices {u} and {v}, already sewn by seam "
                                 f"{seen[key][0]} pair {seen[key][1]}: list each pair once")
            seen[key] = (s, k)
            if any(v in t for t in triangles_of.get(u, ())):
                raise ValueError(f"{label}: seam {s} pair {k} sews vertices {u} and {v} of one triangle: welding "
                                 "would collapse it; sew vertices of different triangles")
        # Normals across the seam: consecutive pairs that are boundary edges on both sides must be
        # wound in opposite directions by their triangles, as the two triangles of an inner edge are.
        for k in range(len(a) - 1):
            ea = edges.get((min(a[k], a[k + 1]), max(a[k], a[k + 1])))
            eb = edges.get((min(b[k], b[k + 1]), max(b[k], b[k + 1])))
            if not ea or not eb or len(ea) != 1 or len(eb) != 1:
                continue
            forward_a = ea[0][1] == (a[k], a[k + 1])
            forward_b = eb[0][1] == (b[k], b[k + 1])
            if forward_a == forward_b:
                raise ValueError(f"{label}: seam {s}: the panels' normals disagree across the seam at pairs {k} and "
                                 f"{k + 1} (edge {int(a[k])}-{int(a[k + 1])} and edge {int(b[k])}-{int(b[k + 1])} "
                                 "are wound the same way, so sewing would fold one panel back onto the other): "
                                 "flip the winding of one panel's triangles (or reverse one side of the seam if its "
                                 "order is wrong)")
        out.append(np.stack([a, b], axis=1))
    if out:  # all seams welded: no triangle may lose a corner (vertices of one triangle merged)
        user_to_merged, _ = _merge_map(n, np.concatenate(out))
        m = user_to_merged[triangles]
        collapsed = np.flatnonzero((m[:, 0] == m[:, 1]) | (m[:, 1] == m[:, 2]) | (m[:, 0] == m[:, 2]))
        if len(collapsed):
            f = int(collapsed[0])
            raise ValueError(f"{label}: the seams together sew two corners of triangle {f} {triangles[f].tolist()} "
                             "into one vertex (a vertex sewn to two neighbours): welding would collapse it; sew "
                             "each vertex to one partner")
    return out


@dataclass
class WeldedMesh:
    """A cloth with some seams welded: merged vertex ``user_to_merged[i]`` stands for user vertex i."""
    user_to_merged: np.ndarray   #: (n_user,) merged index of each user vertex
    merged_to_user: np.ndarray   #: (n_merged,) the first user vertex of each merged vertex
    triangles: np.ndarray        #: (m, 3) merged indices, the user's triangles in order
    rest: np.ndarray             #: (n_merged, 3) rest shape (joint flat layout, or the sewn placement)
    triangle_rest: np.ndarray | None  #: (3m, 3) each triangle's own pattern corners; None: rest's
    flat_bending_rest: bool      #: bending against a flat rest on `rest`'s stencils (no joint layout)


def _merge_map(num_vertices: int, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    roots = _class_roots(num_vertices, pairs.tolist())
    first, user_to_merged = np.unique(roots, return_inverse=True)  # roots are their class's smallest index
    return user_to_merged.astype(np.int64), first.astype(np.int64)


def _seam_frame(points: np.ndarray, rest: np.ndarray, triangles: np.ndarray, seam_vertices: np.ndarray):
    """(centroid, frame rows u, n, w) of one side of a seam in `rest`: u along the seam (first to
    last pair), n the panel's normal beside it, w = n x u; None where the seam is a single point."""
    c = points.mean(axis=0)
    u = points[-1] - points[0]
    if np.linalg.norm(u) < 1e-12:
        return None
    u = u / np.linalg.norm(u)
    touching = np.isin(triangles, seam_vertices).any(axis=1)
    t = triangles[touching]
    normal = np.cross(rest[t[:, 1]] - rest[t[:, 0]], rest[t[:, 2]] - rest[t[:, 0]]).sum(axis=0)
    normal = normal - normal.dot(u) * u
    if np.linalg.norm(normal) < 1e-12:
        return None
    normal /= np.linalg.norm(normal)
    return c, np.stack([u, normal, np.cross(normal, u)])


def _joint_layout(rest: np.ndarray, triangles: np.ndarray, pairs_by_seam: list[np.ndarray]) -> np.ndarray | None:
    """Each panel placed rigidly against the panel it is sewn to, or None where that is impossible
    (a loop of seams, a seam within one panel, a curved seam that does not fit)."""
    label = panels(triangles, len(rest))
    placed = {int(label[0]): np.eye(3)}
    offset = {int(label[0]): np.zeros(3)}
    joins = []
    for pairs in pairs_by_seam:
        pa, pb = label[pairs[:, 0]], label[pairs[:, 1]]
        if len(set(pa.tolist())) != 1 or len(set(pb.tolist())) != 1 or pa[0] == pb[0]:
            return None
        joins.append((int(pa[0]), int(pb[0]), pairs))
    num_panels = int(label.max()) + 1
    if len(joins) > num_panels - 1:
        return None
    layout = rest.copy()
    progress = True
    while progress:
        progress = False
        for p, q, pairs in joins:
            for known, new, cols in ((p, q, (0, 1)), (q, p, (1, 0))):
                if known in placed and new not in placed:
                    side_known, side_new = pairs[:, cols[0]], pairs[:, cols[1]]
                    fk = _seam_frame(layout[side_known], layout, triangles, side_known)
                    fn = _seam_frame(rest[side_new], rest, triangles, side_new)
                    if fk is None or fn is None:
                        return None
                    rotation = fk[1].T @ fn[1]
                    members = label == new
                    layout[members] = (rest[members] - fn[0]) @ rotation.T + fk[0]
                    placed[new] = rotation
                    progress = True
    if len(placed) != num_panels:
        return None
    scale = np.ptp(rest, axis=0).max() + 1e-300
    for pairs in pairs_by_seam:
        if np.abs(layout[pairs[:, 0]] - layout[pairs[:, 1]]).max() > 1e-9 * scale:
            return None
    return layout


def weld(rest: np.ndarray, triangles: np.ndarray, positions: np.ndarray, welded_seams: list[np.ndarray],
         weights: np.ndarray | None = None, sewn_rest: np.ndarray | None = None) -> WeldedMesh:
    """The cloth (user rest, triangles; positions where it is now) with `welded_seams` merged.
    weights (n,): how each merged vertex averages its user vertices' positions for the sewn
    placement (the masses; None: equal); sewn_rest (n, 3, user order): that placement as it was
    (a restored state), instead of the positions'."""
    n = len(rest)
    pairs = np.concatenate(welded_seams) if welded_seams else np.zeros((0, 2), np.int64)
    user_to_merged, merged_to_user = _merge_map(n, pairs)
    merged_triangles = user_to_merged[triangles].astype(np.int32)
    layout = _joint_layout(rest, triangles, welded_seams) if welded_seams else rest
    if layout is not None:
        return WeldedMesh(user_to_merged, merged_to_user, merged_triangles, layout[merged_to_user], None, False)
    if sewn_rest is not None:
        sewn = np.asarray(sewn_rest, dtype=np.float64)[merged_to_user]
    else:
        sewn = average(positions, user_to_merged, np.ones(n) if weights is None else np.asarray(weights, np.float64))
    corners = rest[triangles].reshape(-1, 3)
    return WeldedMesh(user_to_merged, merged_to_user, merged_triangles, sewn, corners, True)


def average(values: np.ndarray, user_to_merged: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Per merged vertex, the weighted mean of its user vertices' rows of `values`."""
    total = np.bincount(user_to_merged, weights=weights)
    out = np.stack([np.bincount(user_to_merged, weights=weights * values[:, d]) for d in range(values.shape[1])],
                   axis=1)
    return out / total[:, None]


class SeamWelder:
    """A :class:`muslin.Simulator`'s seams: checks after each step whether a seam has closed, and
    rebuilds the engine at the merged topology when one has, carrying the state over (positions
    and velocities mass-weighted per merged vertex, so momentum is kept).  Everything the
    Simulator hands out stays in the user's vertex order (a merged vertex's row repeated)."""

    def __init__(self, sim, params, collider_descs, engine_factory):
        self.sim = sim
        self.params = params
        self.collider_descs = collider_descs
        self.engine_factory = engine_factory
        contact = params.self_collision.contact_distance_m if params.self_collision.enabled else 0.0
        self.seams = [c.seams for c in sim.cloths]
        self.welded = [[False] * len(s) for s in self.seams]
        self.meshes: list = [None] * len(sim.cloths)
        self.pin_rows: list = [None] * len(sim.cloths)
        self.weld_distance = []
        for c in sim.cloths:
            d = 2.0 * max(contact, 0.003) if c.weld_distance_m is None else c.weld_distance_m
            if c.seams and params.self_collision.enabled and c.self_collision and d <= contact:
                raise ValueError(f"cloth '{c.name}': weld_distance_m {d} is not above the cloth-cloth contact "
                                 f"distance {contact}, which keeps the seam's sides at least that far apart: the seams "
                                 f"would never weld; use a larger weld_distance_m (None: twice the contact distance)")
            self.weld_distance.append(d)
        self.active = any(self.seams)
        self.user_masses = [np.array(sim._engine.vertex_masses(i)) for i in range(len(sim.cloths))] if self.active else []
        self.base_hash = sim._engine.state()["scene_hash"]
        self.wind = None
        #: Per cloth and seam: the frame (Simulator.frame) at which it welded, None while open.
        self.weld_frames = [[None] * len(s) for s in self.seams]

    @property
    def any_welded(self) -> bool:
        return any(m is not None for m in self.meshes)

    def seam_gaps(self, i: int) -> list[float]:
        """The largest distance between the two vertices of a pair, per seam of cloth i (now)."""
        x = self.user_rows(i, self.sim._engine.positions(i))
        return [float(np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=1).max()) for p in self.seams[i]]

    # --- user order <-> engine order -------------------------------------------------------------------
    def user_rows(self, i: int, rows: np.ndarray) -> np.ndarray:
        mesh = self.meshes[i]
        if mesh is None:
            return rows
        out = np.asarray(rows)[mesh.user_to_merged]
        out.flags.writeable = False
        return out

    def engine_rows(self, i: int, rows: np.ndarray) -> np.ndarray:
        mesh = self.meshes[i]
        return rows if mesh is None else np.asarray(rows)[mesh.merged_to_user]

    def user_pins(self, i: int, targets: np.ndarray) -> np.ndarray:
        """Engine pin rows of cloth i -> the user's pin order (a merged-away pin reads its twin's)."""
        rows = self.pin_rows[i]
        if rows is None:
            return targets
        cloth = self.sim.cloths[i]
        mesh = self.meshes[i]
        kept = mesh.user_to_merged[cloth.pinned[rows]]
        where = {int(v): k for k, v in enumerate(kept)}
        return np.asarray(targets)[[where[int(v)] for v in mesh.user_to_merged[cloth.pinned]]]

    def engine_pins(self, i: int, targets: np.ndarray) -> np.ndarray:
        rows = self.pin_rows[i]
        return targets if rows is None else np.asarray(targets)[rows]

    # --- welding ---------------------------------------------------------------------------------------
    def after_steps(self) -> None:
        if not self.active:
            return
        newly = False
        for i, seams in enumerate(self.seams):
            if not seams or all(self.welded[i]):
                continue
            for s, gap in enumerate(self.seam_gaps(i)):
                if not self.welded[i][s] and gap <= self.weld_distance[i]:
                    self.welded[i][s] = True
                    self.weld_frames[i][s] = self.sim._engine.frame_count
                    newly = True
        if newly:
            self.rebuild(self.user_state())

    def user_state(self) -> dict:
        """The engine's state in user order (merged vertices' rows repeated), with the seams' flags."""
        engine = self.sim._engine
        state = engine.state()
        n = [engine.num_vertices(i) for i in range(len(self.sim.cloths))]
        offsets = np.cumsum([0] + n)
        warm = np.asarray(state["warm_start"]).reshape(-1, 3)
        targets = np.asarray(state["pin_targets"]).reshape(-1, 3)
        pos, vel, ws, pins = [], [], [], []
        for i in range(len(self.sim.cloths)):
            sl = slice(offsets[i], offsets[i + 1])
            pos.append(self.user_rows(i, state["positions"][sl]))
            vel.append(self.user_rows(i, state["velocities"][sl]))
            ws.append(self.user_rows(i, warm[sl]))
            p0 = engine.pin_offset(i)
            pins.append(self.user_pins(i, targets[p0:p0 + engine.num_pins(i)]))
        sewn = [np.full((c.num_vertices, 3), np.nan) if m is None or not m.flat_bending_rest else self.user_rows(i, m.rest)
                for i, (c, m) in enumerate(zip(self.sim.cloths, self.meshes))]
        state.update(positions=np.concatenate(pos), velocities=np.concatenate(vel),
                     warm_start=np.concatenate(ws).ravel(), pin_targets=np.concatenate(pins),
                     scene_hash=self.base_hash,
                     seams_welded=np.array([w for flags in self.welded for w in flags], dtype=np.int8),
                     seams_rest=np.concatenate(sewn))
        return state

    def rebuild(self, user_state: dict, restoring: bool = False) -> None:
        """A new engine at the topology of the seams welded now, continuing from ``user_state``
        (restoring: a state taken from a welded engine, whose merged rows are already equal and
        whose sewn rest shape it carries, so the run continues bit for bit)."""
        sim = self.sim
        offsets = np.cumsum([0] + [c.num_vertices for c in sim.cloths])
        pin_offsets = np.cumsum([0] + [len(c.pinned) for c in sim.cloths])
        warm = np.asarray(user_state["warm_start"]).reshape(-1, 3)
        all_targets = np.asarray(user_state.get("pin_targets", np.zeros((0, 3)))).reshape(-1, 3)
        if len(all_targets) != pin_offsets[-1]:  # another pin set (a bake's pins changed): soft pins aim
            all_targets = None                   # where their vertices are, as the engine does
        descs, pos, vel, ws, pins = [], [], [], [], []
        for i, cloth in enumerate(sim.cloths):
            sl = slice(offsets[i], offsets[i + 1])
            x = np.asarray(user_state["positions"])[sl]
            v = np.asarray(user_state["velocities"])[sl]
            w = warm[sl]
            targets = None if all_targets is None else all_targets[pin_offsets[i]:pin_offsets[i + 1]]
            welded = [p for p, done in zip(self.seams[i], self.welded[i]) if done]
            if not welded:
                self.meshes[i] = self.pin_rows[i] = None
                descs.append(cloth._desc(self.sim.colliders, x))
                pos.append(x), vel.append(v), ws.append(w), pins.append(targets)
                continue
            mass = self.user_masses[i]
            sewn = np.asarray(user_state["seams_rest"])[sl] if restoring and "seams_rest" in user_state else None
            mesh = weld(cloth.rest_vertices, cloth.triangles, x, welded, weights=mass,
                        sewn_rest=None if sewn is None or np.isnan(sewn).any() else sewn)
            merge = (lambda rows: np.asarray(rows)[mesh.merged_to_user]) if restoring else \
                (lambda rows: average(rows, mesh.user_to_merged, mass))
            merged_pins = mesh.user_to_merged[cloth.pinned]
            _, rows = np.unique(merged_pins, return_index=True)
            rows = np.sort(rows)
            open_pairs = [mesh.user_to_merged[p] for p, done in zip(self.seams[i], self.welded[i]) if not done]
            open_pairs = np.concatenate(open_pairs) if open_pairs else np.zeros((0, 2), np.int64)
            open_pairs = open_pairs[open_pairs[:, 0] != open_pairs[:, 1]]
            if len(open_pairs):
                open_pairs = np.unique(np.sort(open_pairs, axis=1), axis=0)
            start = merge(x)
            self.meshes[i], self.pin_rows[i] = mesh, rows
            descs.append(cloth._welded_desc(sim.colliders, mesh, open_pairs, start, rows))
            pos.append(start)
            vel.append(merge(v))
            ws.append(merge(w))
            pins.append(None if targets is None else targets[rows])
        engine = self.engine_factory(descs)
        state = dict(user_state)
        state.update(positions=np.concatenate(pos), velocities=np.concatenate(vel),
                     warm_start=np.concatenate(ws).ravel(), scene_hash=engine.state()["scene_hash"])
        if all_targets is None:
            state.pop("pin_targets", None)
        else:
            state["pin_targets"] = np.concatenate(pins)
        engine.restore_state(state)
        sim._engine = engine
        if self.wind is not None:
            sim.set_wind(self.wind)

    def restore(self, state: dict) -> None:
        """Restores a user-order state (``user_state``), welding or unwelding to its seams' flags."""
        if state.get("scene_hash") != self.base_hash:
            raise ValueError("restore_state: the state is of another scene (its scene_hash differs); restore "
                             "states into a Simulator built with the same cloths, colliders and settings")
        flags = np.asarray(state.get("seams_welded", np.zeros(sum(len(s) for s in self.seams))), dtype=bool)
        if not flags.any() and not self.any_welded:  # open seams: the engine's order is the user's
            self.sim._engine.restore_state(state)
            return
        at = 0
        for i, seams in enumerate(self.seams):
            self.welded[i] = [bool(f) for f in flags[at:at + len(seams)]]
            at += len(seams)
        self.rebuild(state, restoring=True)
