"""s2hgrasp: human grasp generation from single-view scene point clouds.

Implements S2HGrasp (Wang et al., CVPR 2024: Global Perception + DiffuGrasp) with an open,
license-free hand, a procedural object library, an S2HGD-style dataset builder and the
GraspTTA evaluation protocol. Conventions shared by every part are in docs/design.md.
"""

__version__ = "0.1.0"
