"""3DGS models: the raw INRIA parameters, their activations, and the INRIA ``.ply`` layout.

Names are loaded on first use, so the torch-free parts (:class:`GaussianArrays`,
:func:`read_ply_arrays`, :func:`write_ply`) work where torch is not installed (inside Blender).
"""

from ..lazy_exports import lazy_exports

_WHERE = {
    "GaussianArrays": "arrays", "REST_COUNTS": "arrays", "sh_degree_of_rest_count": "arrays",
    "GaussianModel": "model",
    "read_ply": "ply", "read_ply_arrays": "ply", "write_ply": "ply", "ply_property_names": "ply",
    "sigmoid": "activations", "inverse_sigmoid": "activations", "scales": "activations",
    "normalized_quats": "activations", "rotation_matrices": "activations", "covariances": "activations",
}

__all__ = sorted(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE)
