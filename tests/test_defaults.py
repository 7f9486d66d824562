"""One source of truth for defaults: the CLI's options and the panel's properties start from the
core's dataclasses and constants (RigConfig, TrainConfig, the detector's thresholds)."""

import argparse

import pytest

from satsplat_addon.cli.run import add_run_arguments
from satsplat_addon.detect.detector import DEFAULT_CONF, DEFAULT_IOU, EVAL_CONF
from satsplat_addon.pipeline.report import REPORT_FRAMES
from satsplat_addon.pipeline.stages import RigConfig
from satsplat_addon.train.config import TrainConfig


def test_run_options_default_to_the_core():
    p = argparse.ArgumentParser()
    add_run_arguments(p, scene_default="")
    a, rig = p.parse_args([]), RigConfig()
    assert (a.rig, a.radius, a.m, a.seed) == ([rig.method], [rig.radius], rig.m, rig.seed)
    assert (a.conf, a.render_conf, a.iou, a.report_frames) == (EVAL_CONF, DEFAULT_CONF, DEFAULT_IOU, REPORT_FRAMES)


def test_panel_properties_default_to_the_core(addon):
    props = addon.context.scene.satsplat
    rig, cfg = RigConfig(), TrainConfig()
    assert (props.rig_method, props.rig_m, props.rig_seed, props.rig_radius_unit) == (rig.method, rig.m, rig.seed,
                                                                                       rig.radius_unit)
    assert props.rig_radius == pytest.approx(rig.radius)  # Blender keeps floats in float32
    assert (props.train_iterations, props.train_sh_degree, props.train_max_gaussians, props.train_device,
            props.train_threads) == (cfg.iterations, cfg.sh_degree, cfg.max_gaussians, cfg.device, cfg.threads)
    assert props.detect_conf == pytest.approx(EVAL_CONF) and props.detect_render_conf == pytest.approx(DEFAULT_CONF)
    assert props.detect_iou == pytest.approx(DEFAULT_IOU) and props.report_frames == REPORT_FRAMES
