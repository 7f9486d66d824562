"""The end-to-end pipeline on a tiny scene rendered from a Gaussian model (no Blender needed)."""

import json
from dataclasses import replace

import numpy as np
import pytest

from _tiny_scene import TINY_DETECTOR, build_tiny_scene
from satsplat_addon.cli import main
from satsplat_addon.detect import Detector
from satsplat_addon.errors import SatSplatError
from satsplat_addon.evaluate.metrics import evaluate_detections
from satsplat_addon.pipeline import RigConfig, RunSettings, load_scene, run_scene
from satsplat_addon.pipeline.report import write_report


@pytest.fixture(scope="module")
def tiny_scene(tmp_path_factory):
    """8 views of a synthetic satellite at 128x96; ground truth: the alpha mask's box as 'body'."""
    return build_tiny_scene(tmp_path_factory.mktemp("scene"))


@pytest.fixture(scope="module")
def detector():
    return Detector(TINY_DETECTOR, conf=0.01)


def test_run_scene_end_to_end_and_cached(tiny_scene, detector, tmp_path):
    scene = load_scene(tiny_scene)
    settings = RunSettings(rigs=(RigConfig("spherical-fibonacci", 0.05, 3), RigConfig("circular-random", 0.1, 3)),
                           frames=6)
    run = run_scene(scene, detector, settings, tmp_path, log=lambda *a: None)
    assert len(run.frames) == 6
    assert set(run.results) == {("-", "real"), ("-", "tta"), (settings.rigs[0].key, "satsplat"),
                                (settings.rigs[0].key, "wbf"), (settings.rigs[1].key, "satsplat"),
                                (settings.rigs[1].key, "wbf")}
    for key in run.rigs:
        renders = sorted((tmp_path / "rigs" / key / "renders").glob("*.png"))
        assert len(renders) == 18 and all(len(r) == 3 for r in run.renders[key])
    # the 'real' row is the evaluator applied to the real-frame detections themselves
    gt = {n: scene.ground_truth[n] for n in run.names}
    direct = evaluate_detections(dict(zip(run.names, run.real)), gt)
    assert run.metrics[("-", "real")].map50 == pytest.approx(direct.map50, abs=1e-12)
    # the real detections are those of the detector on the frames
    first = detector.detect([np.asarray(__import__("cv2").imread(str(scene.image_path(scene.cameras[run.frames[0]]))))[..., ::-1]])[0]
    assert np.allclose(first.boxes, run.real[0].boxes, atol=1e-4)
    data = json.loads((tmp_path / "results.json").read_text())
    assert {m["method"] for m in data["metrics"]} == {"real", "tta", "satsplat", "wbf"}
    # a second run redoes nothing expensive: renders untouched
    stamp = {p: p.stat().st_mtime_ns for p in (tmp_path / "rigs").rglob("*.png")}
    run2 = run_scene(scene, detector, settings, tmp_path, log=lambda *a: None)
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "rigs").rglob("*.png")} == stamp
    assert run2.metrics[("-", "real")].map50 == run.metrics[("-", "real")].map50
    report = write_report(run, tmp_path / "report", n_frames=2)
    text = report.read_text()
    assert "| rig | method |" in text and (tmp_path / "report" / "map_vs_radius.png").exists()
    assert len(list((tmp_path / "report").glob("real_*.png"))) == 2
    assert len(list((tmp_path / "report").glob("renders_*.png"))) == 2


def test_run_cli(tiny_scene, tmp_path, capsys):
    rc = main(["run", "--scene", str(tiny_scene), "--detector", str(TINY_DETECTOR), "--conf", "0.01", "--rig",
               "circular-equidistant", "--radius", "0.05", "--m", "2", "--frames", "3", "--methods", "real",
               "satsplat", "--out", str(tmp_path / "out")])
    assert rc == 0
    out = capsys.readouterr().out
    assert "| - | real |" in out and (tmp_path / "out" / "report" / "report.md").exists()


def test_run_refuses_a_scene_without_model(tiny_scene, tmp_path, capsys):
    import shutil

    bare = tmp_path / "bare"
    shutil.copytree(tiny_scene, bare)
    (bare / "gaussians.ply").unlink()
    rc = main(["run", "--scene", str(bare), "--detector", str(TINY_DETECTOR), "--out", str(tmp_path / "o")])
    assert rc == 2 and "no 3DGS model" in capsys.readouterr().err


def test_experiment_table_tunes_on_validation_and_scores_on_test(tiny_scene, tmp_path):
    import shutil

    from satsplat_addon.pipeline.experiment import QUICK_GRID, Satellite, Setting, run_experiment

    shutil.copytree(tiny_scene, tmp_path / "scenes" / "tiny")
    setting = Setting("test", frames=8, m=2, radii=(0.05,), rig_methods=("circular-equidistant",),
                      satellites=("unknown",), grid=QUICK_GRID)
    result = run_experiment(setting, tmp_path / "exp", TINY_DETECTOR, tmp_path / "scenes", conf=0.01,
                            render_conf=0.01, catalogue={"unknown": Satellite("unknown", "tiny")},
                            log=lambda *a: None)
    table = result.tables["unknown"]
    assert not set(table.split.val) & set(table.split.test)
    assert {(r.rig, r.method) for r in table.rows} == {("-", "real"), ("-", "tta"),
                                                      ("circular-equidistant_r0.05_m2_s0", "satsplat"),
                                                      ("circular-equidistant_r0.05_m2_s0", "satsplat-paper"),
                                                      ("circular-equidistant_r0.05_m2_s0", "satsplat-guarded"),
                                                      ("circular-equidistant_r0.05_m2_s0", "wbf")}
    # the guard applies the tuned ensemble only where the lower bound of its paired validation gain is above 0
    rig = "circular-equidistant_r0.05_m2_s0"
    tuned, guarded, real_row = table.row(rig, "satsplat"), table.row(rig, "satsplat-guarded"), table.row("-", "real")
    gain = guarded.params["val_gain"]
    applied = gain["low"] > 0
    assert guarded.params["applied"] is applied and gain["low"] <= gain["estimate"] <= gain["high"]
    assert gain["estimate"] == pytest.approx(tuned.val_map50 - real_row.val_map50, abs=1e-9)
    # every row has its test interval and a paired test against the real frames
    for r in table.rows:
        assert r.ci["low"] <= r.test.map50 + 1e-9 and r.test.map50 <= r.ci["high"] + 1e-9
    assert real_row.vs_real["estimate"] == 0 and real_row.vs_real["p_value"] == 1.0
    assert guarded.test.map50 == (tuned if applied else real_row).test.map50
    # the literal method's row searches the same thresholds with every safeguard off
    from satsplat_addon.ensemble import SatSplatParams
    from satsplat_addon.pipeline.params_io import params_from_json

    paper = table.row("circular-equidistant_r0.05_m2_s0", "satsplat-paper").params["all"]
    json.dumps(paper, allow_nan=False)  # strict JSON: infinity travels as "inf"
    chosen = table.row("circular-equidistant_r0.05_m2_s0", "satsplat-paper").params["chosen"]
    assert params_from_json("satsplat", paper) == SatSplatParams.paper(**chosen)
    # the real-frame row is the evaluator on the test frames only
    scene = load_scene(tmp_path / "scenes" / "tiny")
    real = Detector(TINY_DETECTOR, conf=0.01)
    names = [scene.cameras[i].name for i in table.split.test]
    dets = real.detect([__import__("satsplat_addon.detect", fromlist=["read_rgb8"]).read_rgb8(scene.image_dir / n)
                        for n in names])
    direct = evaluate_detections(dict(zip(names, dets)), {n: scene.ground_truth[n] for n in names})
    assert table.row("-", "real").test.map50 == pytest.approx(direct.map50, abs=1e-12)
    md = (tmp_path / "exp" / "table.md").read_text()
    assert "real frames" in md and "circular-equidistant" in md
    # the toy detector's boxes miss the model: the part map is left out, and the table says why
    assert "fall on the model" in table.partmap_skipped and "unknown: no part-map rows:" in md
    assert json.loads((tmp_path / "exp" / "experiment.json").read_text())["tables"]["unknown"]["best_rig"]


def test_a_satellite_never_tuned_on_takes_another_ones_choices(tiny_scene, tmp_path):
    import shutil

    from satsplat_addon.ensemble import make_ensembler
    from satsplat_addon.pipeline.experiment import QUICK_GRID, Satellite, Setting, run_experiment
    from satsplat_addon.pipeline.params_io import params_from_json

    shutil.copytree(tiny_scene, tmp_path / "scenes" / "tiny")
    catalogue = {"unknown": Satellite("unknown", "tiny"), "cad": Satellite("cad", "tiny", tune_on="unknown")}
    setting = Setting("test", frames=8, m=2, radii=(0.05,), rig_methods=("circular-equidistant",),
                      satellites=("cad", "unknown"), grid=QUICK_GRID)
    with pytest.raises(SatSplatError, match="add unknown"):
        run_experiment(replace(setting, satellites=("cad",)), tmp_path / "e0", TINY_DETECTOR, tmp_path / "scenes",
                       catalogue=catalogue, log=lambda *a: None)
    result = run_experiment(setting, tmp_path / "exp", TINY_DETECTOR, tmp_path / "scenes", conf=0.01,
                            render_conf=0.01, catalogue=catalogue, log=lambda *a: None)
    assert list(result.tables) == ["unknown", "cad"]  # the source is tuned first
    src, cad = result.tables["unknown"], result.tables["cad"]
    rig = "circular-equidistant_r0.05_m2_s0"
    assert cad.tuned_on == "unknown" and cad.best_rig == src.best_rig and cad.split is None
    for method in ("satsplat", "satsplat-guarded", "satsplat-paper", "wbf"):
        assert cad.row(rig, method).params["all"] == src.row(rig, method).params["all"]
    if not src.row(rig, "satsplat-guarded").params["applied"]:  # the source's decision travels too
        assert cad.row(rig, "satsplat-guarded").test.map50 == cad.row("-", "real").test.map50
    assert all(np.isnan(r.val_map50) for r in cad.rows)
    # every row still has its interval and its paired test against the real frames, over all frames
    for r in cad.rows:
        assert r.ci["low"] <= r.test.map50 + 1e-9 and r.test.map50 <= r.ci["high"] + 1e-9
        assert r.vs_real["low"] <= r.vs_real["estimate"] <= r.vs_real["high"]
    assert cad.row("-", "real").vs_real["estimate"] == 0 and cad.row("-", "real").vs_real["p_value"] == 1.0
    gap = cad.row(rig, "satsplat").test.map50 - cad.row("-", "real").test.map50
    assert cad.row(rig, "satsplat").vs_real["estimate"] == pytest.approx(gap, abs=1e-9)
    # scored on every frame with the source's parameters: recompute independently
    scene = load_scene(tmp_path / "scenes" / "tiny")
    frames = scene.select(8)
    assert cad.test_frames == tuple(range(len(frames)))
    run_dir = tmp_path / "exp" / "cad"
    assert run_dir.is_dir()
    ens = make_ensembler("satsplat", params_from_json("satsplat", src.row(rig, "satsplat").params["all"]))
    from satsplat_addon.pipeline.stages import ground_truth

    again = run_scene(scene, Detector(TINY_DETECTOR, conf=0.01),
                      RunSettings(rigs=(RigConfig("circular-equidistant", 0.05, 2, 0),), frames=8), run_dir,
                      log=lambda *a: None, render_detector=Detector(TINY_DETECTOR, conf=0.01))
    preds = [ens(again.real[i], again.renders[rig][i]).detections for i in range(len(frames))]
    gts = ground_truth(scene, again.frames)
    names = [str(i) for i in range(len(frames))]
    direct = evaluate_detections(dict(zip(names, preds)), dict(zip(names, gts)))
    assert cad.row(rig, "satsplat").test.map50 == pytest.approx(direct.map50, abs=1e-12)
    md = (tmp_path / "exp" / "table.md").read_text()
    assert "cad: nothing tuned on it" in md
    saved = json.loads((tmp_path / "exp" / "experiment.json").read_text(),
                       parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
    assert saved["tables"]["cad"]["tuned_on"] == "unknown" and saved["tables"]["cad"]["split"]["val"] == []
    assert all(r["val_map50"] is None for r in saved["tables"]["cad"]["rows"])


def test_params_files_round_trip_in_strict_json(tmp_path):
    from satsplat_addon.ensemble import SatSplatParams, WBFParams
    from satsplat_addon.pipeline.params_io import params_to_json, read_params_file

    want = {"satsplat": SatSplatParams.paper(group_iou=0.45), "wbf": WBFParams(iou_thr=0.6)}
    path = tmp_path / "tuned.json"
    path.write_text(json.dumps({m: params_to_json(p) for m, p in want.items()}, allow_nan=False))
    assert read_params_file(path) == want
    path.write_text(json.dumps({"satsplat": {"group_iuo": 0.4}}))
    with pytest.raises(SatSplatError, match="group_iuo"):
        read_params_file(path)


def test_registration_through_depth_in_a_run_and_in_the_table(tiny_scene, detector, tmp_path):
    """Parameters that register through depth make the run render depth; the table's search then
    chooses the registration on validation (the literal row keeps the 2D offset)."""
    from satsplat_addon.ensemble import FrameGeometry, SatSplatParams
    from satsplat_addon.pipeline.table import tune_and_score

    scene = load_scene(tiny_scene)
    rig = RigConfig("circular-equidistant", 0.3, 2)
    settings = RunSettings(rigs=(rig,), frames=8, methods=("real", "satsplat"),
                           satsplat=SatSplatParams(registration="depth", min_active_renders=0.0))
    assert settings.wants_depth and not replace(settings, satsplat=SatSplatParams()).wants_depth
    run = run_scene(scene, detector, settings, tmp_path, log=lambda *a: None)
    renders_dir = tmp_path / "rigs" / rig.key / "renders"
    assert len(list(renders_dir.glob("*.depth.npz"))) == 16
    geometry = run.geometry(rig.key)
    assert len(geometry) == 8 and all(isinstance(g, FrameGeometry) and len(g) == 2 for g in geometry)
    assert geometry[0].real.name == run.names[0] and geometry[0].views[1].camera.name.endswith("_r001.png")
    regs = [r.info.get("registration") for r in run.results[(rig.key, "satsplat")] if not r.info.get("passthrough")]
    assert regs and all(r["method"] == "depth" for r in regs)
    table = tune_and_score(run, "tiny", grid={"group_iou": (0.5,), "fuse_iou": (0.5,)})
    chosen = table.row(rig.key, "satsplat").params["chosen"]
    assert set(chosen) == {"group_iou", "fuse_iou", "registration"}
    assert "registration" not in table.row(rig.key, "satsplat-paper").params["chosen"]
    # the staged search may also take any other option, chosen on validation
    from satsplat_addon.ensemble import DEPTH_AXES, OPTION_AXES

    staged = tune_and_score(run, "tiny", grid={"group_iou": (0.5,), "fuse_iou": (0.5,)}, search="staged")
    row = staged.row(rig.key, "satsplat")
    assert set(row.params["chosen"]) <= {"group_iou", "fuse_iou", "registration"} | set(OPTION_AXES) | set(DEPTH_AXES)
    assert row.val_map50 >= table.row(rig.key, "satsplat").val_map50 - 1e-12
    with pytest.raises(SatSplatError, match="search must be one of"):
        tune_and_score(run, "tiny", search="random")
    # a rig rendered without depth has no geometry, and parameters that need it say so
    plain = run_scene(scene, detector, replace(settings, satsplat=SatSplatParams()), tmp_path / "plain",
                      log=lambda *a: None)
    assert plain.geometry(rig.key) is None
    from satsplat_addon.pipeline.stages import load_geometry

    with pytest.raises(SatSplatError, match="render the rig with depth"):
        load_geometry(scene, plain.frames, plain.rig_objects[rig.key],
                      tmp_path / "plain" / "rigs" / rig.key / "renders")
    # a rig whose renders show nothing (all depth 0) is refused, not registered into an empty result
    for p in renders_dir.glob("*.depth.npz"):
        np.savez_compressed(p.with_suffix(""), depth=np.zeros((96, 128), np.float32))
    with pytest.raises(SatSplatError, match="none of the rig's 16 renders has depth"):
        load_geometry(scene, run.frames, run.rig_objects[rig.key], renders_dir)


def test_the_tables_searches_are_stored_and_reused_only_for_the_same_inputs(tiny_scene, detector, tmp_path,
                                                                         monkeypatch):
    """A rerun of the table takes every search from ``run.out/search`` (the same table, no search
    run); a changed input (here the split), a damaged file or ``cache=False`` searches again."""
    import satsplat_addon.pipeline.table as table_mod
    from satsplat_addon.pipeline.table import tune_and_score

    scene = load_scene(tiny_scene)
    rig = RigConfig("circular-equidistant", 0.2, 3)
    run = run_scene(scene, detector, RunSettings(rigs=(rig,), frames=8), tmp_path, log=lambda *a: None)
    grid = {"group_iou": (0.4, 0.6), "fuse_iou": (0.5,)}
    lines: list[str] = []
    first = tune_and_score(run, "tiny", grid=grid, log=lines.append)
    stored = {p.name for p in (tmp_path / "search").glob("*.json")}
    assert stored == {f"{rig.key}__{label}.json" for label in ("satsplat", "satsplat-paper", "wbf")}
    assert len(lines) == 3 and not any("stored" in ln for ln in lines)
    calls = {"n": 0}
    real_grid = table_mod.grid_search

    def counting(*a, **k):
        calls["n"] += 1
        return real_grid(*a, **k)

    monkeypatch.setattr(table_mod, "grid_search", counting)
    lines.clear()
    again = tune_and_score(run, "tiny", grid=grid, log=lines.append)
    assert calls["n"] == 0 and all("stored" in ln for ln in lines)
    assert json.dumps(again.to_json()) == json.dumps(first.to_json())
    # a damaged file is searched again, and the result is the first one's
    (tmp_path / "search" / f"{rig.key}__wbf.json").write_text("{not json")
    repaired = tune_and_score(run, "tiny", grid=grid)
    assert calls["n"] == 1 and json.dumps(repaired.to_json()) == json.dumps(first.to_json())
    # another split (blocks of 4 frames, not 6) is another search: nothing stored is reused
    tune_and_score(run, "tiny", grid=grid, block=4)
    assert calls["n"] == 4
    tune_and_score(run, "tiny", grid=grid, block=4, cache=False)
    assert calls["n"] == 7
