"""The part library and its families (pure core: sampling, meshes, roles, datasets' specs, images)."""

import hashlib
import json

import numpy as np
import pytest

from satsplat_addon.cameras import Camera, look_at_rotation
from satsplat_addon.errors import SatSplatError
from satsplat_addon.synth.augment import ImageAugment, augment_image
from satsplat_addon.synth.capture import intrinsics_for
from satsplat_addon.synth.dataset import DatasetSpec, design_splits
from satsplat_addon.synth.families import FAMILIES, TEST_FAMILIES, TRAIN_FAMILIES, VAL_FAMILIES
from satsplat_addon.synth.lighting import REGIMES, sun_direction, varied_lighting
from satsplat_addon.synth.meshing import part_mesh
from satsplat_addon.synth.sampler import sample_design

# sha256 (first 16 hex) of the sorted-key JSON of designs sampled before the part library was
# added: the test family must give exactly the same spacecraft for ever (the default scene and
# the experiment's unknown satellite are seeds of it), and so must `known`.
FROZEN = {
    "unknown/0": "5eceeb5dda96e511", "unknown/1": "26bea71255a708dd", "unknown/2": "4b30d7a571293706",
    "unknown/3": "59310a0b30486924", "unknown/6": "5144cad0d62e224f", "unknown/7": "29c13df5791b74df",
    "unknown/42": "d4d4b95659dccc5f", "unknown/777": "7f152fc0e4936b28", "unknown/1000003": "014d1613666cd887",
    "known/0": "21a24b9d8e196f70", "known/1": "1072478c74a05d0d", "known/2": "69398501c5d6f9ae",
    "known/3": "17fdf1b2a98b5eb3", "known/6": "49832ace68c59fd8", "known/7": "f891953c2368e49d",
    "known/42": "745da7eba100625f", "known/777": "531cef9b46853b77", "known/1000003": "9af24b9072018824",
}


@pytest.mark.parametrize("key", sorted(FROZEN))
def test_frozen_families_give_the_same_designs(key):
    family, seed = key.split("/")
    d = sample_design(family, int(seed))
    assert hashlib.sha256(json.dumps(d.to_json(), sort_keys=True).encode()).hexdigest()[:16] == FROZEN[key]


def test_roles():
    assert len(TRAIN_FAMILIES) >= 9 and "known" in TRAIN_FAMILIES
    assert VAL_FAMILIES == ("weather_geo",) and TEST_FAMILIES == ("unknown",)
    # the frozen families' records keep their old keys (their fingerprints do not change)
    assert "engine_faces" not in FAMILIES["unknown"].to_json() and "dish_offset" in FAMILIES["geo_comsat"].to_json()


def _shape_kinds(design):
    kinds = set()
    for p in design.parts:
        k = p.shape
        if p.shape == "dish" and p.params.get("offset", 0) > 0:
            k = "offset_dish"
        elif p.shape == "horn" and p.params.get("conical"):
            k = "conical_horn"
        elif p.name.startswith(("phased_array", "apogee_motor", "rcs")):
            k = p.name.rsplit("_", 1)[0]
        kinds.add(k)
    return kinds


def test_the_library_covers_the_part_kinds_of_real_spacecraft():
    kinds = set()
    for name in TRAIN_FAMILIES:
        for seed in range(25):
            kinds |= _shape_kinds(sample_design(name, seed))
    want = {"dish", "offset_dish", "horn", "conical_horn", "helix", "rod", "patch_array", "phased_array",
            "nozzle", "apogee_motor", "rcs", "hall_thruster", "ion_thruster", "star_tracker", "box", "hex_prism",
            "oct_prism", "cylinder", "panel_wing", "disc_array"}
    assert want <= kinds, want - kinds


def _is_library_shape(p) -> bool:
    return (p.shape in ("helix", "hall_thruster", "ion_thruster", "star_tracker", "oct_prism")
            or (p.shape == "dish" and p.params.get("offset", 0) > 0) or (p.shape == "horn" and p.params.get("conical")))


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_every_family_samples_valid_designs(family):
    totals = {}
    for seed in range(12):
        d = sample_design(family, seed)
        counts = d.class_counts()
        assert counts["body"] == 1 and counts["antenna"] >= 1
        for k, v in counts.items():
            totals[k] = totals.get(k, 0) + v
        for p in d.parts:  # the library's shapes' meshes lie inside the part's local bounds
            if not _is_library_shape(p):
                continue  # the original shapes' bounds are approximate (and frozen: they set the test scenes' range)
            V = np.asarray(part_mesh(p).vertices)
            lo, hi = p.local_bounds()
            assert (V >= lo - 1e-9).all() and (V <= hi + 1e-9).all(), (family, seed, p.name)
    assert all(v > 0 for k, v in totals.items() if k != "thruster") and totals["thruster"] > 0


def test_dataset_specs_refuse_test_and_missing_families():
    with pytest.raises(SatSplatError, match="'unknown' is test-only"):
        DatasetSpec(families=("known", "unknown"))
    with pytest.raises(SatSplatError, match="'unknown' is test-only"):
        DatasetSpec(family="unknown")
    with pytest.raises(SatSplatError, match="test-only"):
        DatasetSpec(families=("known",), val_families=("unknown",), val_family_designs=2)
    with pytest.raises(SatSplatError, match="unknown design family 'nope'"):
        DatasetSpec(families=("known", "nope"))
    with pytest.raises(SatSplatError, match="role 'val'"):
        DatasetSpec(families=("known", "weather_geo"))
    with pytest.raises(SatSplatError, match="both a training and"):
        DatasetSpec(families=("known", "relay"), val_families=("relay",), val_family_designs=1)
    with pytest.raises(SatSplatError, match=">= 1 design each"):
        DatasetSpec(families=("known",), val_families=("weather_geo",))


def test_multi_family_split_by_design_and_family():
    spec = DatasetSpec(families=("known", "relay", "gnss"), val_families=("weather_geo",), val_family_designs=4,
                       designs=30, val_fraction=0.2, seed=3)
    splits = design_splits(spec)
    assert len(splits) == 34 and splits[30:] == ["valfam"] * 4 and splits[:30].count("val") == 6
    fams = [spec.family_of(i) for i in range(34)]
    assert fams[:3] == ["known", "relay", "gnss"] and set(fams[30:]) == {"weather_geo"}
    assert "valfam" not in {splits[i] for i in range(30)}
    rec = spec.to_json()
    assert rec["families"] == ["known", "relay", "gnss"] and rec["val_families"] == ["weather_geo"]
    assert "families" not in DatasetSpec().to_json()  # the classic record is unchanged


def test_synth_dataset_cli_refuses_the_test_family(tmp_path, capsys):
    from satsplat_addon.cli import main

    out = tmp_path / "ds"
    assert main(["synth", "dataset", "--out", str(out), "--families", "known,unknown"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "test-only" in err[0] and "Traceback" not in err[0]
    assert not out.exists()


def _camera():
    W, H = 64, 48
    c = np.array([6.0, -2.0, 1.5])
    R = look_at_rotation(c, np.zeros(3), (0, 0, 1))
    return Camera(**intrinsics_for(W, H, 45.0), R=R, t=-R @ c)


def test_varied_lighting_regimes():
    cam = _camera()
    rng = np.random.default_rng(0)
    n = 3000
    angles, eclipse, earth = [], 0, 0
    for _ in range(n):
        light = varied_lighting(rng, cam)
        d = sun_direction(light, cam)
        angles.append(np.degrees(np.arccos(np.clip(d @ -cam.forward, -1, 1))))
        eclipse += light.sun_strength == 0
        if light.earth_visible:
            earth += 1  # the Earth disc lies within 15 deg of the view cone's edge
            assert np.degrees(np.arccos(np.clip(np.dot(light.earth_direction, cam.forward), -1, 1))) \
                <= light.earth_radius_deg + 15 + 1e-6
    angles = np.array(angles)
    p_uniform = REGIMES["eclipse"] + REGIMES["earthshine"]  # their sun is uniform on the sphere
    front = REGIMES["front"] + p_uniform * (1 - np.cos(np.radians(80))) / 2
    assert abs(np.mean(angles < 80) - front) < 0.03
    assert abs(np.mean((angles >= 120) & (angles < 170)) - REGIMES["back"]
               - p_uniform * (np.cos(np.radians(120)) - np.cos(np.radians(170))) / 2) < 0.03
    assert abs(eclipse / n - REGIMES["eclipse"]) < 0.015 and abs(earth / n - 0.2) < 0.03


def test_augment_is_seeded_and_keeps_shape():
    rng = np.random.default_rng(1)
    img = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
    aug = ImageAugment(exposure=0.5, vignette=0.5, motion_blur=0.5, blur=0.5, noise=0.5, salt_pepper=0.5,
                       jpeg=0.5, cutout=0.5)
    a, steps_a = augment_image(img, aug, np.random.default_rng([4, 2]))
    b, steps_b = augment_image(img, aug, np.random.default_rng([4, 2]))
    assert steps_a == steps_b and np.array_equal(a, b) and a.shape == img.shape and a.dtype == np.uint8
    same, steps = augment_image(img, ImageAugment(), np.random.default_rng(0))
    assert steps == [] and np.array_equal(same, img)
    with pytest.raises(SatSplatError, match="in \\[0, 1\\]"):
        ImageAugment(blur=1.5)


def test_augment_steps_do_what_they_say():
    flat = np.full((40, 60, 3), 200, np.uint8)
    v, steps = augment_image(flat, ImageAugment(vignette=1.0), np.random.default_rng(0))
    assert steps == ["vignette"] and v[20, 30, 0] == 200 and v[0, 0, 0] < 200 and v[0, 0, 0] >= 200 * 0.4 - 1
    sp, steps = augment_image(flat, ImageAugment(salt_pepper=1.0), np.random.default_rng(0))
    changed = np.any(sp != flat, axis=2)
    assert steps == ["salt_pepper"] and 0 < changed.mean() < 0.007 and set(np.unique(sp[changed])) <= {0, 255}
    bl, _ = augment_image(flat, ImageAugment(blur=1.0, motion_blur=1.0), np.random.default_rng(0))
    assert np.array_equal(bl, flat)  # blurring a flat image changes nothing
    cut, steps = augment_image(flat, ImageAugment(cutout=1.0), np.random.default_rng(0))
    assert steps == ["cutout"] and 0 < np.any(cut != flat, axis=2).mean() < 3 * 0.2 * 1.6 * 0.2 * 1.6 * 40 / 60 + 0.01
