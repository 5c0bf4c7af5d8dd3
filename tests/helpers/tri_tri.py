"""The tests' exact triangle-triangle intersection counter: re-exported from `muslin.intersections`
(engine-independent numpy, exact predicates), where `muslin bench blender` uses it too."""
from muslin.intersections import (  # noqa: F401
    brute_force_pairs,
    count_intersections,
    edge_triangle_crossings,
    intersecting_pairs_between,
    intersecting_triangle_pairs,
    mesh_edges,
)
