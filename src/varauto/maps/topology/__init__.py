"""The topology of a map's free space: geodesic Voronoi regions and via points derived from it.

* :mod:`~varauto.maps.topology.voronoi`: which via point each free cell is nearest to along
  the free space, and which via points are neighbours (their regions touch);
* :mod:`~varauto.maps.topology.skeleton`: the medial axis as a graph (junctions, ends);
* :mod:`~varauto.maps.topology.derive`: rooms, doors, junctions and ends as named via points
  for a map that gives none (a ROS ``map.yaml`` as map_saver writes it), and a default task.
"""

from varauto.maps.topology.derive import default_task, derive_via_points, rederived, with_topology
from varauto.maps.topology.voronoi import VoronoiPartition, geodesic_voronoi, voronoi_of

__all__ = [
    "VoronoiPartition",
    "default_task",
    "derive_via_points",
    "geodesic_voronoi",
    "rederived",
    "voronoi_of",
    "with_topology",
]
