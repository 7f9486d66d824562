"""The satsplat command line: sub-commands run in-process, errors print without a traceback."""

import json

from satsplat_addon.cli import main
from satsplat_addon.poses import write_transforms_json
from satsplat_addon.rig import read_rig

from conftest import orbit_cameras


def test_rig_command_writes_rig_and_plot(tmp_path, capsys):
    cams = orbit_cameras(10)
    write_transforms_json(tmp_path / "transforms.json", cams)
    rc = main(["rig", "--poses", str(tmp_path / "transforms.json"), "--method", "circular-random", "--radius",
               "0.5", "--radius-unit", "world", "--m", "4", "--seed", "3", "--out", str(tmp_path / "rig")])
    assert rc == 0
    rig = read_rig(tmp_path / "rig")
    assert len(rig.cameras) == 40 and rig.radius == 0.5 and rig.seed == 3
    png = (tmp_path / "rig" / "rig.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    meta = json.loads((tmp_path / "rig" / "rig.json").read_text())
    assert meta["radius_unit"] == "world" and meta["standoff"] == 0.5
    assert "attention centre" in capsys.readouterr().out


def test_errors_are_one_line_without_traceback(tmp_path, capsys):
    rc = main(["rig", "--poses", str(tmp_path / "missing.json"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("satsplat: error:") and "missing.json" in err and "Traceback" not in err


def test_demo_runs_on_the_embedded_scene(tmp_path):
    """The README's main job with the shipped scene, model and detector, cut down to 2 frames x 2 renders."""
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--frames", "2", "--m", "2", "--radius", "0.05"]) == 0
    assert (out / "report" / "report.md").exists()
    assert len(list((out / "rigs").glob("*/renders/*.png"))) == 8  # 2 rigs x 2 frames x 2 renders


def test_experiment_quick_setting_runs_on_the_embedded_scene(tmp_path, capsys):
    """The CI-sized experiment: 12 frames x 4 renders of the unknown satellite, every rig method at radius 0.1."""
    out = tmp_path / "exp"
    assert main(["experiment", "--setting", "quick", "--out", str(out), "--scenes", str(tmp_path / "scenes")]) == 0
    table = (out / "table.md").read_text()
    for label in ("real frames", "image TTA", "part map", "part map + frames", "circular-random",
                  "circular-equidistant", "spherical-random", "spherical-fibonacci"):
        assert f"| {label} |" in table
    res = json.loads((out / "experiment.json").read_text())["tables"]["unknown"]
    assert res["tuned_on"] == "unknown" and not set(res["split"]["val"]) & set(res["split"]["test"])
    # real, TTA, the part map alone and fused; then per rig SatSplatYOLO, guarded, + part map, literal, WBF
    assert len(res["rows"]) == 4 + 4 * 5 and "partmap_skipped" not in res
    assert (out / "unknown" / "partmap" / "partmap.ply").is_file()
    assert "table ->" in capsys.readouterr().out


def test_experiment_refuses_bad_radii(tmp_path, capsys):
    assert main(["experiment", "--radii", "0.1", "-1", "--out", str(tmp_path / "e")]) == 2
    assert "argument --radii: must be a number above 0, got -1" in capsys.readouterr().err


def test_experiment_depth_and_search_options_reach_the_setting(tmp_path, monkeypatch, capsys):
    from satsplat_addon.pipeline import experiment

    seen = {}

    def fake(setting, out, *a, **k):
        seen["setting"] = setting
        return experiment.ExperimentResult(setting)

    monkeypatch.setattr(experiment, "run_experiment", fake)
    base = ["experiment", "--out", str(tmp_path / "e"), "--scenes", str(tmp_path / "s")]
    assert main(base) == 0
    assert (seen["setting"].depth, seen["setting"].search) == (False, "grid")
    assert main(base + ["--depth", "--search", "staged", "--satellites", "known-train", "unknown"]) == 0
    s = seen["setting"]
    assert (s.depth, s.search, s.satellites) == (True, "staged", ("known-train", "unknown"))
    assert main(base + ["--search", "random"]) == 2
    assert "invalid choice" in capsys.readouterr().err
