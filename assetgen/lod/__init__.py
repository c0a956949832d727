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
from .chain import Lod, build_lods
from .decimation import decimate
from .measure import LodReport, measure_lod
from .options import LodError, LodOptions
from .regions import detail_mask, estimate_mouth_width, lip_line, tearing_vertices
from .surface import SurfaceMap, locate, transfer_shapes

__all__ = ["Lod", "LodError", "LodOptions", "LodReport", "SurfaceMap", "build_lods", "decimate", "detail_mask",
           "estimate_mouth_width", "lip_line", "locate", "measure_lod", "tearing_vertices", "transfer_shapes"]
