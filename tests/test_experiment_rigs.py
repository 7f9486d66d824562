"""Choosing an experiment's rigs from an earlier experiment's validation scores (``--rigs-from``)."""

import json
import shutil

import pytest

from _tiny_scene import TINY_DETECTOR, build_tiny_scene
from satsplat_addon.cli import main
from satsplat_addon.errors import SatSplatError
from satsplat_addon.pipeline import RigConfig
from satsplat_addon.pipeline.experiment import QUICK_GRID, Satellite, Setting, best_rigs, run_experiment


@pytest.mark.parametrize("cfg", [RigConfig("circular-random", 0.5, 8, 0), RigConfig("spherical-fibonacci", 1.0, 64, 3),
                                 RigConfig("circular-equidistant", 0.05, 2, 0, "world"),
                                 RigConfig("spherical-random", 0.125, 4, 12)])
def test_a_rig_key_names_its_configuration(cfg):
    assert RigConfig.from_key(cfg.key) == cfg


@pytest.mark.parametrize("key", ["circular-random", "circular-random_r0.5_m8", "circular-random_x0.5_m8_s0",
                                 "circular-random_r_m8_s0", "circular-random_r0.5_m8.5_s0", "warped_r0.5_m8_s0"])
def test_a_malformed_rig_key_is_refused(key):
    with pytest.raises(SatSplatError):
        RigConfig.from_key(key)


def _row(rig, method, val):
    return {"rig": rig, "method": method, "val_map50": val}


def _experiment(tmp_path):
    rows = [_row("-", "real", 0.9),  # the real frames score best but are no rig
            _row("circular-random_r0.1_m8_s0", "satsplat", 0.50),
            _row("circular-random_r0.1_m8_s0", "wbf", 0.99),  # another method's score is not SatSplatYOLO's
            _row("circular-random_r0.5_m8_s0", "satsplat", 0.52),
            _row("spherical-fibonacci_r1_m8_s0", "satsplat", 0.50),
            _row("spherical-random_r0.5_m8_s0", "satsplat", 0.49),
            _row("circular-equidistant_r1_m8_s0", "satsplat-guarded", 0.7)]
    other = [_row("circular-equidistant_r0.5_m8_s0", "satsplat", 0.3), _row("circular-random_r1_m8_s0", "satsplat", 0.4)]
    transferred = [_row("circular-random_r0.1_m8_s0", "satsplat", None)]
    data = {"setting": "reduced", "tables": {
        "unknown": {"tuned_on": "unknown", "rows": rows},
        "known": {"tuned_on": "known", "rows": other},
        "sentinel-6": {"tuned_on": "unknown", "rows": transferred}}}
    path = tmp_path / "experiment.json"
    path.write_text(json.dumps(data))
    return path


def test_best_rigs_ranks_satsplat_rows_by_validation_ties_in_table_order(tmp_path):
    chosen = dict(best_rigs(_experiment(tmp_path), 3))
    assert set(chosen) == {"unknown", "known"}  # Sentinel-6 was tuned on the unknown satellite
    assert chosen["unknown"] == (("circular-random", 0.5), ("circular-random", 0.1), ("spherical-fibonacci", 1.0))
    assert chosen["known"] == (("circular-random", 1.0), ("circular-equidistant", 0.5))  # fewer than 3 rows
    assert dict(best_rigs(_experiment(tmp_path), 1))["unknown"] == (("circular-random", 0.5),)
    setting = Setting("t", frames=None, m=64, radii=(0.1,), chosen_rigs=best_rigs(_experiment(tmp_path), 2))
    rigs = setting.rigs_for(Satellite("sentinel-6", "s6", tune_on="unknown"), seed=0)
    assert [r.key for r in rigs] == ["circular-random_r0.5_m64_s0", "circular-random_r0.1_m64_s0"]
    with pytest.raises(SatSplatError, match="no rigs were chosen for satellite known-train"):
        setting.rigs_for(Satellite("known-train", "kt"), seed=0)
    # without chosen rigs: every method x radius, as before
    plain = Setting("t", frames=None, m=8, radii=(0.1, 0.5), rig_methods=("circular-random", "spherical-random"))
    assert len(plain.rigs_for(Satellite("unknown", "u"), seed=0)) == 4


def test_best_rigs_refuses_what_it_cannot_use(tmp_path):
    with pytest.raises(SatSplatError, match="at least 1"):
        best_rigs(_experiment(tmp_path), 0)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"setting": "x"}))
    with pytest.raises(SatSplatError, match="not an experiment.json"):
        best_rigs(bad, 3)
    bad.write_text(json.dumps({"tables": {"unknown": {"rows": [_row("-", "real", 0.5)]}}}))
    with pytest.raises(SatSplatError, match="no SatSplatYOLO row"):
        best_rigs(bad, 3)
    with pytest.raises(SatSplatError, match="cannot read"):
        best_rigs(tmp_path / "missing.json", 3)


def test_the_cli_refuses_rigs_from_a_missing_file_and_two_rig_choices(tmp_path, capsys):
    assert main(["experiment", "--rigs-from", str(tmp_path / "none.json"), "--scenes", str(tmp_path),
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "none.json" in err and "Traceback" not in err
    assert main(["experiment", "--rigs-from", str(_experiment(tmp_path)), "--radii", "0.5", "--scenes", str(tmp_path),
                 "--out", str(tmp_path / "o")]) == 2
    assert "give one of them" in capsys.readouterr().err


def test_an_experiment_runs_the_chosen_rigs_only(tmp_path):
    scene = build_tiny_scene(tmp_path / "scenes" / "tiny")
    shutil.copytree(scene, tmp_path / "scenes" / "tiny2")
    catalogue = {"unknown": Satellite("unknown", "tiny"), "cad": Satellite("cad", "tiny2", tune_on="unknown")}
    chosen = (("unknown", (("circular-equidistant", 0.05),)),)
    setting = Setting("test", frames=8, m=2, radii=(0.1, 0.5), rig_methods=("circular-random",),
                      satellites=("unknown", "cad"), grid=QUICK_GRID, chosen_rigs=chosen)
    result = run_experiment(setting, tmp_path / "exp", TINY_DETECTOR, tmp_path / "scenes", conf=0.01,
                            render_conf=0.01, catalogue=catalogue, log=lambda *a: None)
    for name in ("unknown", "cad"):
        assert {r.rig for r in result.tables[name].rows} == {"-", "circular-equidistant_r0.05_m2_s0"}
        assert sorted(p.name for p in (tmp_path / "exp" / name / "rigs").iterdir()) == ["circular-equidistant_r0.05_m2_s0"]
    saved = json.loads((tmp_path / "exp" / "experiment.json").read_text())
    assert saved["chosen_rigs"] == {"unknown": [["circular-equidistant", 0.05]]}
