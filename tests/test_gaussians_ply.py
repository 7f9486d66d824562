"""INRIA .ply reading/writing: round trips, exporter variants, and every refusal."""

import numpy as np
import pytest
import torch

from satsplat_addon.errors import SatSplatError
from satsplat_addon.gaussians import GaussianModel, ply_property_names, read_ply, write_ply
from satsplat_addon.gaussians import ply as ply_module

INRIA_ORDER = ply_property_names


def random_params(rng, n=7, degree=3):
    k = (degree + 1) ** 2 - 1
    return dict(means=rng.normal(size=(n, 3)), f_dc=rng.normal(size=(n, 3)), f_rest=rng.normal(size=(n, k, 3)),
                opacity=rng.normal(size=n), log_scales=rng.normal(size=(n, 3)), quats=rng.normal(size=(n, 4)))


def columns(params):
    """The INRIA property values by name, written out independently of the reader/writer."""
    n, k = params["f_rest"].shape[:2]
    cols = {"x": params["means"][:, 0], "y": params["means"][:, 1], "z": params["means"][:, 2],
            "nx": np.zeros(n), "ny": np.zeros(n), "nz": np.zeros(n), "opacity": params["opacity"]}
    for c in range(3):
        cols[f"f_dc_{c}"] = params["f_dc"][:, c]
        cols[f"scale_{c}"] = params["log_scales"][:, c]
        for j in range(k):  # channel-major: f_rest_{c*K + j} is channel c, coefficient j
            cols[f"f_rest_{c * k + j}"] = params["f_rest"][:, j, c]
    for c in range(4):
        cols[f"rot_{c}"] = params["quats"][:, c]
    return cols


def hand_ply(path, cols, order=None, fmt="binary_little_endian", types=None, count=None, extra_header="",
             before=b"", after=b"", cut=0):
    """Write a PLY by hand: ``cols`` name -> values, ``order`` property order, ``types`` name -> ply type."""
    order = list(cols) if order is None else order
    types = types or {}
    n = len(next(iter(cols.values())))
    np_types = {"float": "f4", "double": "f8", "uchar": "u1", "int": "i4"}
    endian = "<" if fmt != "binary_big_endian" else ">"
    dtype = np.dtype([(name, endian + np_types[types.get(name, "float")]) for name in order])
    rows = np.zeros(n, dtype=dtype)
    for name in order:
        rows[name] = cols[name]
    header = (f"ply\nformat {fmt} 1.0\ncomment written by hand\n{extra_header}element vertex "
              f"{n if count is None else count}\n"
              + "".join(f"property {types.get(name, 'float')} {name}\n" for name in order) + "end_header\n")
    data = rows.tobytes()
    path.write_bytes(header.encode() + before + (data[:-cut] if cut else data) + after)
    return path


def assert_model_equals(model, params, atol=0.0):
    for key, value in params.items():
        np.testing.assert_allclose(getattr(model, key).numpy(), value.astype(np.float32), atol=atol, rtol=0)


@pytest.mark.parametrize("degree", [0, 1, 2, 3])
def test_write_read_round_trip(tmp_path, degree):
    params = random_params(np.random.default_rng(degree), degree=degree)
    model = GaussianModel.from_numpy(**params)
    path = write_ply(tmp_path / "m.ply", model)
    back = read_ply(path)
    assert back.sh_degree == degree and len(back) == 7
    assert_model_equals(back, params)


def test_written_file_is_inria_layout(tmp_path):
    params = random_params(np.random.default_rng(1), degree=3)
    path = write_ply(tmp_path / "m.ply", GaussianModel.from_numpy(**params))
    raw = path.read_bytes()
    header, data = raw.split(b"end_header\n", 1)
    lines = header.decode().splitlines()
    assert lines[:3] == ["ply", "format binary_little_endian 1.0", "element vertex 7"]
    names = [ln.split()[2] for ln in lines[3:]]
    assert all(ln.startswith("property float ") for ln in lines[3:])
    expected = (["x", "y", "z", "nx", "ny", "nz"] + [f"f_dc_{i}" for i in range(3)]
                + [f"f_rest_{i}" for i in range(45)] + ["opacity"] + [f"scale_{i}" for i in range(3)]
                + [f"rot_{i}" for i in range(4)])
    assert names == expected == INRIA_ORDER(3)
    rows = np.frombuffer(data, dtype=np.dtype([(n, "<f4") for n in names]))
    for name, value in columns(params).items():
        np.testing.assert_array_equal(rows[name], value.astype(np.float32))


@pytest.mark.parametrize("variant", ["shuffled", "no_normals", "extra_properties", "double", "big_endian",
                                     "other_elements", "degree1"])
def test_reads_exporter_variants(tmp_path, variant):
    degree = 1 if variant == "degree1" else 3
    params = random_params(np.random.default_rng(2), degree=degree)
    cols = columns(params)
    kw = {}
    order = list(cols)
    if variant == "shuffled":
        order = list(np.random.default_rng(0).permutation(order))
    elif variant == "no_normals":
        order = [n for n in order if n not in ("nx", "ny", "nz")]
    elif variant == "extra_properties":
        cols.update(red=np.full(7, 200), green=np.full(7, 10), blue=np.full(7, 3), filter_3D=np.ones(7))
        order = order + ["red", "green", "blue", "filter_3D"]
        kw["types"] = {"red": "uchar", "green": "uchar", "blue": "uchar"}
    elif variant == "double":
        kw["types"] = {n: "double" for n in order}
    elif variant == "big_endian":
        kw["fmt"] = "binary_big_endian"
    elif variant == "other_elements":  # a scalar element before the vertices, a face list after them
        kw["extra_header"] = "element camera 2\nproperty float fx\nproperty int id\n"
        kw["before"] = np.zeros(2, dtype=[("fx", "<f4"), ("id", "<i4")]).tobytes()
        kw["after"] = b"\x03\x00\x00\x00\x00\x01\x00\x00\x00\x02\x00\x00\x00"
    path = hand_ply(tmp_path / "v.ply", cols, order=order, **kw)
    if variant == "other_elements":  # declare the trailing face element in the header too
        raw = path.read_bytes().replace(b"end_header\n", b"element face 1\nproperty list uchar int vertex_indices\n"
                                        b"end_header\n")
        path.write_bytes(raw)
    model = read_ply(path)
    assert model.sh_degree == degree
    assert_model_equals(model, params, atol=1e-6 if variant == "double" else 0.0)


def test_read_into_float64(tmp_path):
    params = random_params(np.random.default_rng(3), degree=2)
    path = write_ply(tmp_path / "m.ply", GaussianModel.from_numpy(**params))
    m = read_ply(path, dtype=torch.float64)
    assert m.dtype == torch.float64 and m.means.shape == (7, 3)


def _err(path, match):
    with pytest.raises(SatSplatError, match=match) as e:
        read_ply(path)
    assert str(path) in str(e.value)


def test_refuses_ascii(tmp_path):
    cols = columns(random_params(np.random.default_rng(4), degree=0))
    path = tmp_path / "a.ply"
    header = ("ply\nformat ascii 1.0\nelement vertex 7\n" + "".join(f"property float {n}\n" for n in cols)
              + "end_header\n")
    body = "\n".join(" ".join(str(cols[n][i]) for n in cols) for i in range(7))
    path.write_text(header + body)
    _err(path, "ASCII PLY is not supported")


@pytest.mark.parametrize("content,match", [
    (b"\x89PNG\r\n\x1a\n....", "not a PLY file"),
    (b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n", "no 'end_header'"),
    (b"ply\nformat binary_middle_endian 1.0\nelement vertex 1\nproperty float x\nend_header\n", "unknown PLY format"),
    (b"ply\nelement vertex 1\nproperty float x\nend_header\n", "no 'format' line"),
    (b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float128 x\nend_header\n",
     "unsupported property"),
    (b"ply\nformat binary_little_endian 1.0\nelement face 1\nproperty float x\nend_header\n" + bytes(4), "no 'vertex'"),
])
def test_refuses_non_3dgs_headers(tmp_path, content, match):
    path = tmp_path / "bad.ply"
    path.write_bytes(content)
    _err(path, match)


def test_refuses_missing_file(tmp_path):
    _err(tmp_path / "nope.ply", "cannot read")


def test_refuses_missing_property(tmp_path):
    cols = columns(random_params(np.random.default_rng(5), degree=1))
    del cols["rot_3"]
    _err(hand_ply(tmp_path / "m.ply", cols), r"\['rot_3'\] are missing")


def test_refuses_duplicate_property(tmp_path):
    cols = columns(random_params(np.random.default_rng(5), degree=0))
    path = hand_ply(tmp_path / "m.ply", cols)
    path.write_bytes(path.read_bytes().replace(b"property float nz\n", b"property float x\n"))
    _err(path, "properties twice")


@pytest.mark.parametrize("drop,match", [("f_rest_23", "match no SH degree"), ("f_rest_4", "missing")])
def test_refuses_bad_f_rest_set(tmp_path, drop, match):
    cols = columns(random_params(np.random.default_rng(6), degree=2))  # f_rest_0..23
    del cols[drop]
    if drop == "f_rest_4":
        cols["f_rest_24"] = np.zeros(7)  # still 24 of them, but not numbered 0..23
    _err(hand_ply(tmp_path / "m.ply", cols), match)


def test_refuses_list_property_in_vertex(tmp_path):
    cols = columns(random_params(np.random.default_rng(7), degree=0))
    path = hand_ply(tmp_path / "m.ply", cols)
    path.write_bytes(path.read_bytes().replace(b"end_header\n", b"property list uchar int idx\nend_header\n"))
    _err(path, "list properties")


def test_refuses_list_element_before_vertex(tmp_path):
    cols = columns(random_params(np.random.default_rng(7), degree=0))
    path = hand_ply(tmp_path / "m.ply", cols, extra_header="element face 1\nproperty list uchar int vertex_indices\n")
    _err(path, "comes before 'vertex'")


def test_refuses_zero_gaussians(tmp_path):
    cols = {k: v[:0] for k, v in columns(random_params(np.random.default_rng(8), degree=0)).items()}
    _err(hand_ply(tmp_path / "m.ply", cols), "zero Gaussians")


def test_refuses_truncated_file(tmp_path):
    cols = columns(random_params(np.random.default_rng(9), degree=3))
    _err(hand_ply(tmp_path / "m.ply", cols, cut=5), "truncated PLY")
    _err(hand_ply(tmp_path / "n.ply", cols, count=8), "truncated PLY")


@pytest.mark.parametrize("name,value", [("scale_1", np.nan), ("f_rest_17", np.inf), ("x", -np.inf),
                                        ("opacity", np.nan)])
def test_refuses_non_finite_values(tmp_path, name, value):
    cols = columns(random_params(np.random.default_rng(10), degree=3))
    cols[name] = cols[name].copy()
    cols[name][4] = value
    _err(hand_ply(tmp_path / "m.ply", cols), f"'{name}' has .*NaN or infinite")


def test_write_refuses_empty_model_and_is_atomic(tmp_path, monkeypatch):
    empty = GaussianModel.from_numpy(**{k: v[:0] for k, v in random_params(np.random.default_rng(0)).items()})
    with pytest.raises(SatSplatError, match="zero Gaussians"):
        write_ply(tmp_path / "e.ply", empty)
    model = GaussianModel.from_numpy(**random_params(np.random.default_rng(11)))
    path = write_ply(tmp_path / "m.ply", model)
    before = path.read_bytes()

    other = GaussianModel.from_numpy(**random_params(np.random.default_rng(12)))

    def fail(*args, **kwargs):  # the first row block, after the header has been written
        raise OSError("disk full")

    with monkeypatch.context() as m, pytest.raises(SatSplatError, match="m.ply: cannot write: disk full"):
        m.setattr(ply_module.np, "zeros", fail)
        write_ply(path, other)
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["m.ply"]
