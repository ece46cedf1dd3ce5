"""Object library: procedural parametric families and mesh-folder loading.

``make_object(category, seed)`` builds one of the ``CATEGORIES`` families (``library.py``);
``load_mesh_folder(path)`` reads user meshes (``folder.py``); ``iter_objects(spec)`` names a set
of either with one string (``spec.py``). All give ``ObjectMesh`` (``mesh.py``): watertight,
metres, origin at the bounding-box centre, z up.
"""

from s2hgrasp.objects.folder import load_mesh_folder
from s2hgrasp.objects.library import CATEGORIES, SIZE_RANGES_CM, make_object
from s2hgrasp.objects.mesh import MeshError, ObjectMesh
from s2hgrasp.objects.spec import ObjectSpec, iter_objects, parse_object_spec

__all__ = [
    "CATEGORIES",
    "SIZE_RANGES_CM",
    "MeshError",
    "ObjectMesh",
    "ObjectSpec",
    "iter_objects",
    "load_mesh_folder",
    "make_object",
    "parse_object_spec",
]
