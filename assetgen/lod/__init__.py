"""Levels of detail: lighter copies of a head that keep every blendshape, with their errors measured.

Decimation is quadric edge collapse (fast-simplification), made region-aware without per-vertex weights.

1. **Regions** (:mod:`.regions`). A head carries no labels, so they are derived: vertices a shape
   moves, open borders (eye sockets, lid rims), everything within a small distance of either (teeth
   and mouth cavity behind the lips) and small closed parts (eyeballs) form the *detail* region; the
   rest (skull, neck, ears) is *static*. The detail region keeps ``detail_weight`` times the vertex
   fraction of the static one.
2. **Locking** (:mod:`.decimation`). A region is decimated as the sub-mesh of the triangles it
   touches, with every vertex outside it locked: the regions stay stitched (the shared border does
   not move) and no crack can open. Small parts first (each to the detail fraction, so the quadrics
   cannot feed a finely ringed eyeball to the lips), then the rest of the detail region, then the
   static region.
3. **Pins** (:mod:`.regions`). Some vertices are never collapsed: the lips' meeting line (found from
   the shapes: close at rest, far apart on the mesh, pulled apart by a shape), so the mouth keeps its
   outline and closes exactly; the two ends of any edge a shape stretches to several times its length
   (the mouth corners: collapsing them webs the opening); and parts too small to lose a vertex (a
   tooth modelled as a box).
4. **Refinement** (:mod:`.chain`). Each level is measured (:func:`measure_lod`); full-head vertices
   deformed worse than ``max_error`` of the mouth width are pinned and the level is decimated again,
   within a budget.

Each LOD vertex knows the full-head vertex it descends from and the cluster of vertices collapsed into
it. Shapes, in-betweens and UVs are transferred (:mod:`.surface`) by projecting the LOD vertex onto the
closest point of the full-head triangles around its own cluster and interpolating there, so a
lower-lip vertex never lands on the upper lip (they share no edge), and a vertex decimation left in
place gets its deltas exactly. Searching wider (three rings) already lets vertices jump across the
lips on the sample head.
"""
from importlib import import_module

# where each public name lives; a module is imported on first use, so ``lod.options`` stays cheap for the
# bake's chain check (the decimation stack imports scipy.spatial and fast-simplification)
_HOMES = {"Lod": "chain", "build_lods": "chain", "decimate": "decimation", "LodReport": "measure", "measure_lod": "measure",
          "LodOptions": "options", "detail_mask": "regions", "estimate_mouth_width": "regions",
          "lip_line": "regions", "tearing_vertices": "regions", "SurfaceMap": "surface", "locate": "surface",
          "transfer_shapes": "surface"}
__all__ = sorted(_HOMES)


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(f".{_HOMES[name]}", __name__), name)
