"""3DGS models: the raw INRIA parameters, their activations, and the INRIA ``.ply`` layout.

Names are loaded on first use, so the torch-free parts (:class:`GaussianArrays`,
:func:`read_ply_arrays`, :func:`write_ply`) work where torch is not installed (inside Blender).
"""

from importlib import import_module

_WHERE = {
    "GaussianArrays": "arrays", "REST_COUNTS": "arrays", "sh_degree_of_rest_count": "arrays",
    "GaussianModel": "model",
    "read_ply": "ply", "read_ply_arrays": "ply", "write_ply": "ply", "ply_property_names": "ply",
    "sigmoid": "activations", "inverse_sigmoid": "activations", "scales": "activations",
    "normalized_quats": "activations", "rotation_matrices": "activations", "covariances": "activations",
}

__all__ = sorted(_WHERE)


def __getattr__(name):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f".{_WHERE[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__
