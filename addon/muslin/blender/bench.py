"""The Blender side of `muslin bench blender` (:mod:`muslin.bench.blender`): Blender's built-in
cloth against Muslin on the paper's two scenes.

Scenes (paper sec. 6.1, built as in `muslin.bench.collisions.build_scene`):

    dress    `scenes.dress` (~4,500 vertices) draping on `scenes.mannequin` (~27,000 vertices),
             24 frames = 1 s
    ribbon   `scenes.ribbon_planes`: the 0.05 m x 2.00 m ribbon (4,147 vertices) falling onto two
             inclined planes and the floor, 132 frames = 5.5 s

Each scene is built once as Blender mesh objects (world space, identity transforms); the positions
Blender holds (float32) are read back and are what Muslin and the checker get, so all sides start
from the same meshes. Runs, stepped frame by frame in lockstep (the order rotating each frame, so
load from other processes hits all alike), each timed per frame:

    blender_defaults   Blender's Cloth modifier with its default settings and self-collision on
                       (quality 5 steps per frame, collision quality 2, distance_min and
                       self_distance_min 0.015 m)
    blender_quality    the same with BLENDER_QUALITY: more steps and collision passes, and the
                       smallest distances that avoided visible penetration in a short sweep
    blender_matched    Blender's defaults at Muslin's physics: vertex mass from cotton's areal
                       density (0.15 kg/m^2 x cloth area / vertices), distance_min 5 mm (Muslin's
                       collider contact distance), self_distance_min 3 mm (its cloth-cloth one)
    muslin             `muslin.Simulator` at quality "default" (3 substeps, dt 1/72 s), cotton, self-collision on,
                       `--threads` threads (default: all cores)
    muslin_1_thread    the same on 1 thread (skipped when --threads is 1)

Blender runs one scene per configuration (`Scene.frame_set(f)` for f = 2, 3, ...: the point cache
simulates each new frame from the previous one; frame 1 is the rest state), at 24 fps. Its time per
frame is the wall time of `frame_set`, which also evaluates the colliders' Collision modifiers;
Muslin's is the wall time of `advance_frame`. Colliders carry a Collision modifier with
thickness_outer = Muslin's collider contact distance (the engine default) in both Blender configurations; cloth
friction and material are each engine's own defaults (Blender's default cloth; Muslin's cotton and
the scenes' friction), so the comparison is of each engine as shipped, not of identical materials.

OpenMP waiting: `import muslin` limits libgomp's spinning (see muslin/__init__.py), which matters
here because Blender's own threads share the cores. Blender's threads (TBB) sleep.

At the last frame, every run's cloth is checked by the same exact checker, `muslin.intersections`:
cloth-cloth triangle pairs sharing no vertex that intersect, and cloth-collider pairs. Reported
beside them: the largest edge stretch against the rest mesh. How BLENDER_QUALITY was chosen, and
the measured results: docs/benchmarks.md.

`measure(...)` returns the JSON document; `format_report(result)` its tables. Import
:mod:`muslin.bench.blender` first (or set BLENDER_USER_RESOURCES) to keep bpy out of the user's
Blender profile.
"""

from __future__ import annotations

import os
import platform
import time

import bpy
import numpy as np

from muslin import Material
from muslin.bench.blender import BLENDER_CONFIGS, MATCHED_MASS, SCENE_FRAMES, SCENES
from muslin.bench.collisions import build_scene
from muslin.intersections import count_intersections, mesh_edges
from muslin.simulation import collider_default

__all__ = ["measure", "format_report", "BlenderRun", "MuslinRun"]

FRAMES_PER_SECOND = 24
CONTACT_DISTANCE_M = collider_default("contact_distance_m")
MATCHED_DENSITY_KG_M2 = Material.preset("cotton").density_kg_m2  # what Muslin's cotton weighs
_CLOTH_SETTINGS = {"quality", "mass"}  # the rest are collision settings


# --- the Blender side -------------------------------------------------------------------------------

def _mesh_object(scene, name, vertices, triangles):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(np.asarray(vertices, float).tolist(), [], np.asarray(triangles, int).tolist())
    mesh.update()
    ob = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(ob)
    return ob


def _area(vertices, triangles):
    v, t = np.asarray(vertices, float), np.asarray(triangles, int)
    return 0.5 * np.linalg.norm(np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]), axis=1).sum()


def _mesh_arrays(mesh):
    """(vertices float64 from Blender's float32, triangles int64) of a triangle-only mesh."""
    co = np.empty(3 * len(mesh.vertices), np.float32)
    mesh.vertices.foreach_get("co", co)
    tri = np.empty(3 * len(mesh.polygons), np.int32)
    mesh.polygons.foreach_get("vertices", tri)
    return co.reshape(-1, 3).astype(np.float64), tri.reshape(-1, 3).astype(np.int64)


class BlenderRun:
    """One Blender scene: the cloth with a Cloth modifier (`settings` overrides) and the colliders
    with Collision modifiers; `step()` simulates the next frame."""

    def __init__(self, name, data, settings, frames):
        scene = self.scene = bpy.data.scenes.new(name)
        scene.render.fps, scene.render.fps_base = FRAMES_PER_SECOND, 1.0
        scene.frame_start, scene.frame_end = 1, frames + 1
        v, t, pinned = data["cloth"]
        self.cloth = _mesh_object(scene, f"{name}_cloth", v, t)
        mod = self.cloth.modifiers.new("Cloth", "CLOTH")
        for key, value in settings.items():
            if value == MATCHED_MASS:  # cotton's areal density over the cloth's area, per vertex (kg)
                value = MATCHED_DENSITY_KG_M2 * _area(v, t) / len(v)
            setattr(mod.settings if key in _CLOTH_SETTINGS else mod.collision_settings, key, value)
        if len(pinned):
            group = self.cloth.vertex_groups.new(name="pin")
            group.add([int(i) for i in pinned], 1.0, "REPLACE")
            mod.settings.vertex_group_mass = "pin"
        mod.point_cache.frame_start, mod.point_cache.frame_end = 1, frames + 1
        self.settings = {"quality": mod.settings.quality, "mass": mod.settings.mass,
                         **{k: getattr(mod.collision_settings, k) for k in (
                             "use_self_collision", "collision_quality", "distance_min", "self_distance_min")}}
        self.colliders = []
        for cv, ct, cname in data["colliders"]:
            ob = _mesh_object(scene, f"{name}_{cname}", cv, ct)
            ob.modifiers.new("Collision", "COLLISION")
            ob.collision.thickness_outer = CONTACT_DISTANCE_M
            self.colliders.append((ob, cname))
        self.settings["collider_thickness_outer"] = self.colliders[0][0].collision.thickness_outer if self.colliders else None
        with bpy.context.temp_override(scene=scene, view_layer=scene.view_layers[0]):
            self.depsgraph = bpy.context.evaluated_depsgraph_get()
        self.frame = 1
        scene.frame_set(1)

    def rest_meshes(self):
        """The cloth and colliders in world space as Blender holds them: (v, t), [(v, t, name)]."""
        cloth = _mesh_arrays(self.cloth.data)
        return cloth, [(*_mesh_arrays(ob.data), cname) for ob, cname in self.colliders]

    def step(self):
        self.frame += 1
        self.scene.frame_set(self.frame)

    def positions(self):
        ob = self.cloth.evaluated_get(self.depsgraph)
        v, _ = _mesh_arrays(ob.data)
        m = np.array(ob.matrix_world)
        return v @ m[:3, :3].T + m[:3, 3]

    def remove(self):
        meshes = [self.cloth.data] + [ob.data for ob, _ in self.colliders]
        for ob in [self.cloth] + [ob for ob, _ in self.colliders]:
            bpy.data.objects.remove(ob)
        for mesh in meshes:
            bpy.data.meshes.remove(mesh)
        bpy.data.scenes.remove(self.scene)


class MuslinRun:
    def __init__(self, cloth, colliders, pinned, friction, threads):
        import muslin

        self.error = None
        c = muslin.Cloth(cloth[0], cloth[1], material="cotton", pinned=pinned, name="cloth")
        cols = [muslin.Collider(v, t, contact_distance_m=CONTACT_DISTANCE_M, friction=friction, name=n) for v, t, n in colliders]
        self.sim = muslin.Simulator(c, colliders=cols, threads=threads, self_collision=True)  # quality "default"
        self.settings = {"threads": threads, "substeps": self.sim.substeps, "dt": self.sim.dt, "material": "cotton",
                         "self_collision": True, "collider_contact_distance_m": CONTACT_DISTANCE_M, "friction": friction}

    def step(self):
        self.sim.advance_frame()

    def positions(self):
        return np.array(self.sim.positions(0), dtype=np.float64)


# --- measurement ------------------------------------------------------------------------------------

def measure(scene_keys=SCENES, threads=1, frames=None, quick=False, scale=1.0, configs=None,
            muslin=True, log=lambda m: None) -> dict:
    """Bakes every scene in `scene_keys` with each Blender configuration in `configs` (default
    BLENDER_CONFIGS) and, if `muslin`, with Muslin on `threads` threads (and 1); returns the document."""
    from muslin import _engine

    configs = BLENDER_CONFIGS if configs is None else configs
    result = {"meta": {"quick": bool(quick), "scale": scale, "fps": FRAMES_PER_SECOND,
                       "threads": threads, "hardware_threads": _engine.hardware_threads(),
                       "blender_version": bpy.app.version_string, "machine": platform.machine(),
                       "python": platform.python_version(), "load_average_start": _loadavg(),
                       "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
                       "gomp_spincount": os.environ.get("GOMP_SPINCOUNT"),
                       "blender_configs": {k: dict(v) for k, v in configs.items()},
                       "checker": "muslin.intersections (exact predicates; proper crossings only)"},
              "scenes": {}}
    bpy.ops.wm.read_factory_settings(use_empty=True)
    for key in scene_keys:
        n_frames = frames or SCENE_FRAMES[key]
        data = build_scene(key, scale)
        runs = {name: BlenderRun(f"{key}_{name}", data, settings, n_frames) for name, settings in configs.items()}
        first = next(iter(runs.values())) if runs else None
        if first is not None:
            (cv, ct), colliders = first.rest_meshes()
        else:
            cv, ct = np.asarray(data["cloth"][0], float), np.asarray(data["cloth"][1], np.int64)
            colliders = [(np.asarray(v, float), np.asarray(t, np.int64), n) for v, t, n in data["colliders"]]
        if muslin:
            for th in sorted({threads, 1}, reverse=True):
                runs["muslin" if th == threads else "muslin_1_thread"] = MuslinRun(
                    (cv, ct), colliders, data["cloth"][2], data["friction"], th)
        names = list(runs)
        log(f"{key}: cloth {len(cv)} vertices, colliders {sum(len(c[0]) for c in colliders)} vertices, "
            f"{n_frames} frames; runs {names}")
        seconds = {name: [] for name in names}
        for frame in range(n_frames):
            order = names[frame % len(names):] + names[:frame % len(names)]
            for name in order:
                r = runs[name]
                if getattr(r, "error", None):
                    continue
                start = time.perf_counter()
                try:
                    r.step()
                except Exception as error:  # muslin.SimulationError: report it, keep the other runs going
                    r.error = f"{type(error).__name__}: {error}"
                    log(f"{key}: {name} failed at frame {frame + 1}: {r.error}")
                    continue
                seconds[name].append(time.perf_counter() - start)
            if (frame + 1) % max(1, n_frames // 6) == 0 or frame + 1 == n_frames:
                log(f"{key}: frame {frame + 1}/{n_frames}: " + ", ".join(
                    f"{n} {np.mean(seconds[n]):.3f} s/frame" for n in names if seconds[n]))
        rest_len = _edge_lengths(cv, ct)
        rows = {}
        for name in names:
            r = runs[name]
            x = r.positions()
            start = time.perf_counter()
            counts = count_intersections(x, ct, colliders)
            stretch = _edge_lengths(x, ct) / rest_len - 1.0
            secs = seconds[name]
            rows[name] = {
                "engine": "blender" if name in configs else "muslin",
                "settings": r.settings,
                "frames": len(secs),
                "sec_per_frame": float(np.mean(secs)) if secs else 0.0,
                "median_sec_per_frame": float(np.median(secs)) if secs else 0.0,
                "frame_seconds": [float(s) for s in secs],
                "self_intersections": counts["self"],
                "collider_intersections": counts["colliders"],
                "per_collider": counts["per_collider"],
                "max_edge_stretch": float(stretch.max()),
                "checker_seconds": time.perf_counter() - start,
                "checker_tested_edge_triangle_pairs": counts["tested_edge_triangle"],
                "error": getattr(r, "error", None),
            }
            log(f"{key}: {name}: {rows[name]['sec_per_frame']:.3f} s/frame, {counts['self']} self and "
                f"{counts['colliders']} collider intersecting pairs (checked in {rows[name]['checker_seconds']:.1f} s)")
        ratios = {}
        for base in ("muslin", "muslin_1_thread"):
            if base in rows and rows[base]["sec_per_frame"] > 0:
                for name in configs:
                    ratios[f"{name}/{base}"] = rows[name]["sec_per_frame"] / rows[base]["sec_per_frame"]
        result["scenes"][key] = {"cloth_vertices": int(len(cv)), "cloth_triangles": int(len(ct)),
                                 "collider_vertices": int(sum(len(c[0]) for c in colliders)),
                                 "frames": n_frames, "seconds_simulated": n_frames / FRAMES_PER_SECOND,
                                 "runs": rows, "time_ratios": ratios}
        for name in configs:
            runs[name].remove()
    result["meta"]["load_average_end"] = _loadavg()
    return result


def _edge_lengths(x, triangles):
    e = mesh_edges(triangles)
    return np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)


def _loadavg():
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except (AttributeError, OSError):
        return None


def format_report(result: dict) -> str:
    meta = result["meta"]
    lines = [f"muslin bench blender: Blender {meta['blender_version']} vs Muslin ({meta['threads']} threads of "
             f"{meta['hardware_threads']}), {meta['fps']} fps"
             + (f", SCALE {meta['scale']} (not the benchmark's sizes)" if meta["scale"] != 1.0 else "")
             + (" --quick" if meta["quick"] else "")
             + f"; load average {meta['load_average_start']} -> {meta.get('load_average_end')}"]
    lines.append(f"  OpenMP waiting: OMP_WAIT_POLICY={meta.get('omp_wait_policy')}, "
                 f"GOMP_SPINCOUNT={meta.get('gomp_spincount')}")
    for name, cfg in meta["blender_configs"].items():
        lines.append(f"  {name}: Blender defaults + " + ", ".join(f"{k}={v}" for k, v in cfg.items()))
    for key, sc in result["scenes"].items():
        lines.append("")
        lines.append(f"== {key}: cloth {sc['cloth_vertices']} vertices, colliders {sc['collider_vertices']} vertices, "
                     f"{sc['frames']} frames ({sc['seconds_simulated']:.2f} s)")
        base = "muslin" if "muslin" in sc["runs"] else None
        lines.append(f"  {'run':<18} {'frames':>6} {'s/frame':>9} {'x Muslin':>9} {'self pairs':>11} "
                     f"{'collider pairs':>15} {'max stretch':>12}")
        for name, row in sc["runs"].items():
            label = f"muslin ({row['settings']['threads']} thr)" if row["engine"] == "muslin" else name
            ratio = sc["time_ratios"].get(f"{name}/{base}")
            lines.append(f"  {label:<18} {row['frames']:>6} {row['sec_per_frame']:9.3f} "
                         f"{(f'{ratio:8.1f}x' if ratio is not None else ''):>9} {row['self_intersections']:>11} "
                         f"{row['collider_intersections']:>15} {row['max_edge_stretch']:11.1%}"
                         + (f"  FAILED: {row['error']}" if row["error"] else ""))
    lines.append("")
    lines.append("s/frame: wall time per frame (Blender: Scene.frame_set; Muslin: advance_frame); x Muslin: "
                 "Blender's s/frame over Muslin's (all threads); pairs: intersecting triangle pairs at the last "
                 "frame, by the same exact checker (muslin.intersections).")
    return "\n".join(lines)

