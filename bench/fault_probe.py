"""Probe the command line as a hostile user would and print a table of what came back.

Each probe runs ``python -m satsplat_addon ...`` in a subprocess on tiny inputs (an 8-frame
128x96 scene, the test suite's tiny ONNX detector) and records the exit code, whether stderr
is exactly one line, whether it holds a traceback, and a short note (what was left behind or
what the command claimed). Run from the repository root:

    PYTHONPATH=$PWD nice -n 5 python bench/fault_probe.py [--only NAME ...] [--jobs 2]

A good row reads ``2 | yes | no`` (or ``0`` for the rows that probe a silent wrong result,
where the note says what happened).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO))

DETECTOR = REPO / "tests" / "fixtures" / "ultralytics" / "tiny.onnx"
TIMEOUT = 120


def cli(*argv, cwd, limit_bytes=None, timeout=TIMEOUT):
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}

    def limit():
        if limit_bytes is not None:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    t = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "satsplat_addon", *map(str, argv)], cwd=cwd, env=env,
                           capture_output=True, text=True, timeout=timeout, preexec_fn=limit)
    except subprocess.TimeoutExpired:
        return None, "", f"timeout after {timeout} s", time.perf_counter() - t
    return p.returncode, p.stdout, p.stderr, time.perf_counter() - t


def tree(path: Path) -> list[str]:
    if not path.exists():
        return []
    if path.is_file():
        return [path.name]
    return sorted(str(p.relative_to(path)) for p in path.rglob("*"))


# ------------------------------------------------------------------------------------ fixtures
def make_fixtures(root: Path) -> dict:
    from _tiny_scene import build_tiny_scene

    from satsplat_addon.cli import main

    scene = build_tiny_scene(root / "scene", n=8, width=64, height=48, gaussians=800)
    rig = root / "rig"
    assert main(["rig", "--poses", str(scene), "--m", "2", "--out", str(rig), "--no-plot"]) == 0
    renders = root / "renders"
    assert main(["render", "--model", str(scene / "gaussians.ply"), "--rig", str(rig), "--out", str(renders)]) == 0
    afile = root / "a_file.txt"
    afile.write_text("not a folder\n")
    return {"scene": scene, "rig": rig, "renders": renders, "file": afile, "ply": scene / "gaussians.ply"}


def copy_scene(fx, work: Path) -> Path:
    dst = work / "scene"
    shutil.copytree(fx["scene"], dst)
    return dst


def ply_with(fx, work: Path, mutate) -> Path:
    """A copy of the scene's PLY with ``mutate(header_bytes, body_bytes) -> bytes``."""
    data = fx["ply"].read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    out = work / "model.ply"
    out.write_bytes(mutate(data[:end], data[end:]))
    return out


def log_scale_100(header: bytes, body: bytes) -> bytes:
    names = [ln.split()[-1] for ln in header.decode().splitlines() if ln.startswith("property")]
    stride = 4 * len(names)
    col = names.index("scale_0")
    buf = bytearray(body)
    for i in range(len(buf) // stride):
        for k in range(3):
            struct.pack_into("<f", buf, i * stride + 4 * (col + k), 100.0)
    return header + bytes(buf)


def halve_count(header: bytes, body: bytes) -> bytes:
    lines = header.decode().splitlines(keepends=True)
    for i, ln in enumerate(lines):
        if ln.startswith("element vertex"):
            lines[i] = f"element vertex {int(ln.split()[2]) // 2}\n"
    return "".join(lines).encode() + body


# ------------------------------------------------------------------------------------ probes
def probes(fx):
    scene, rig, ply, afile = fx["scene"], fx["rig"], fx["ply"], fx["file"]
    P = {}

    def probe(fn):
        P[fn.__name__] = fn
        return fn

    # 1. unusable output paths
    @probe
    def rig_out_is_file(w):
        return cli("rig", "--poses", scene, "--out", afile, cwd=w)

    @probe
    def rig_out_under_file(w):
        return cli("rig", "--poses", scene, "--out", afile / "sub", cwd=w)

    @probe
    def rig_write_fails_midway(w):
        out = w / "rig"
        shutil.copytree(rig, out)
        (out / "rig.png").unlink(missing_ok=True)
        before = json.loads((out / "rig.json").read_text())["m"]
        r = cli("rig", "--poses", scene, "--m", "20", "--out", out, "--no-plot", cwd=w, limit_bytes=50_000)
        after = json.loads((out / "rig.json").read_text())["m"] if (out / "rig.json").exists() else None
        cams = sum(1 for ln in (out / "sparse/0/images.txt").read_text().splitlines()
                   if ln.strip() and not ln.startswith("#"))
        return (*r[:3], f"rig.json m {before}->{after}, images.txt {cams} cameras")

    @probe
    def render_out_is_file(w):
        return cli("render", "--model", ply, "--rig", rig, "--out", afile, cwd=w)

    @probe
    def detect_out_is_file(w):
        return cli("detect", "--model", DETECTOR, "--images", scene / "images", "--out", afile, cwd=w)

    @probe
    def sfm_out_is_file(w):
        return cli("sfm", "--images", scene / "images", "--out", afile, "--max-features", "200", cwd=w)

    @probe
    def run_out_is_file(w):
        return cli("run", "--scene", scene, "--detector", DETECTOR, "--m", "1", "--frames", "2", "--out", afile, cwd=w)

    @probe
    def synth_out_is_file(w):
        return cli("synth", "scene", "--out", afile, "--frames", "2", "--width", "32", "--height", "24",
                   "--samples", "1", cwd=w)

    @probe
    def train_out_is_folder(w):
        out = w / "exists"
        out.mkdir()
        r = cli("train", "--scene", scene, "--out", out, "--iterations", "3", "--quiet", cwd=w)
        return (*r[:3], f"left beside it: {sorted(p.name for p in w.iterdir() if p.name != 'exists')}")

    @probe
    def evaluate_json_is_folder(w):
        cli("detect", "--model", DETECTOR, "--images", scene / "images", "--out", w / "det", cwd=w)
        return cli("evaluate", "--pred", w / "det", "--gt", scene / "annotations.json", "--json", w, cwd=w)

    # 2. unchecked numbers
    def detect_opt(*opts):
        def f(w):
            out = w / "det"
            r = cli("detect", "--model", DETECTOR, "--images", scene / "images", "--out", out, *opts, cwd=w)
            said = r[1].strip()[:50] if r[0] == 0 else r[2].strip()[-50:]
            return (*r[:3], f"{said!r}; left {len(tree(out))} entries")
        return f

    P["detect_batch_-1"] = detect_opt("--batch", "-1")
    P["detect_batch_0"] = detect_opt("--batch", "0")
    P["detect_imgsz_0"] = detect_opt("--imgsz", "0")
    P["detect_conf_nan"] = detect_opt("--conf", "nan")

    def evaluate_opt(*opts):
        def f(w):
            r = cli("evaluate", "--pred", w / "det", "--gt", scene / "annotations.json", *opts, cwd=w)
            return (*r[:3], " ".join(r[1].split()[-12:])[:70] if r[0] == 0 else "")
        return f

    def with_detections(f):
        def g(w):
            cli("detect", "--model", DETECTOR, "--images", scene / "images", "--out", w / "det", "--conf", "0.001",
                cwd=w)
            return f(w)
        return g

    P["evaluate_max_dets_-1"] = with_detections(evaluate_opt("--max-dets", "-1"))
    P["evaluate_max_dets_0"] = with_detections(evaluate_opt("--max-dets", "0"))

    @probe
    def train_lr_nan(w):
        out = w / "m.ply"
        r = cli("train", "--scene", scene, "--out", out, "--iterations", "3", "--position-lr-init", "nan", "--quiet",
                cwd=w)
        return (*r[:3], f"wrote {out.name}: {out.exists()}")

    @probe
    def rig_m_100000(w):
        r = cli("rig", "--poses", scene, "--m", "100000", "--out", w / "r", "--no-plot", cwd=w, timeout=30)
        return (*r[:3], f"{r[3]:.1f} s")

    P["rig_seed_-1"] = lambda w: cli("rig", "--poses", scene, "--seed", "-1", "--out", w / "r", cwd=w)
    P["rig_radius_-1"] = lambda w: cli("rig", "--poses", scene, "--radius", "-1", "--out", w / "r", cwd=w)
    P["rig_standoff_inf"] = lambda w: cli("rig", "--poses", scene, "--standoff", "inf", "--out", w / "r", cwd=w)
    P["run_frames_0"] = lambda w: cli("run", "--scene", scene, "--detector", DETECTOR, "--frames", "0",
                                      "--out", w / "o", cwd=w)
    P["sfm_overlap_0"] = lambda w: cli("sfm", "--images", scene / "images", "--out", w / "o", "--overlap", "0",
                                       cwd=w)

    def render_ply(mutate):
        def f(w):
            model = ply_with(fx, w, mutate)
            out = w / "r"
            r = cli("render", "--model", model, "--rig", rig, "--out", out, cwd=w)
            return (*r[:3], r[1].strip().splitlines()[0][:60] if r[0] == 0 else "")
        return f

    P["ply_log_scale_100"] = render_ply(log_scale_100)
    P["ply_count_below_data"] = render_ply(halve_count)

    @probe
    def images_txt_cut_in_name(w):
        s = copy_scene(fx, w)
        p = s / "sparse/0/images.txt"
        text = p.read_text()
        cut = text.rindex(".png", 0, len(text) // 2)
        p.write_text(text[:cut])
        r = cli("rig", "--poses", s, "--out", w / "r", "--no-plot", cwd=w)
        return (*r[:3], r[1].strip().splitlines()[0][:50] if r[0] == 0 else "")

    # 3. resume that trusts existence
    @probe
    def render_resume_truncated(w):
        out = w / "r"
        shutil.copytree(fx["renders"], out)
        victim = sorted(out.glob("*.png"))[0]
        victim.write_bytes(victim.read_bytes()[:40])
        r = cli("render", "--model", ply, "--rig", rig, "--out", out, cwd=w)
        return (*r[:3], r[1].strip().splitlines()[-1][:40] if r[0] == 0 else "")

    @probe
    def stale_manifest_tmp(w):
        out = w / "r"
        shutil.copytree(fx["renders"], out)
        (out / "..satsplat-manifest.k1ll3d_x.tmp.json").write_text("{")
        r = cli("render", "--model", ply, "--rig", rig, "--out", out, cwd=w)
        return (*r[:3], f"stale tmp left: {len(list(out.glob('.*tmp*')))}")

    @probe
    def detect_removed_input(w):
        imgs = w / "imgs"
        shutil.copytree(scene / "images", imgs)
        out = w / "det"
        cli("detect", "--model", DETECTOR, "--images", imgs, "--out", out, cwd=w)
        sorted(imgs.glob("*.png"))[0].unlink()
        r = cli("detect", "--model", DETECTOR, "--images", imgs, "--out", out, cwd=w)
        return (*r[:3], f"records for 7 images: {len(list((out / 'detections').glob('*.json')))}")

    @probe
    def train_rerun_without_resume(w):
        out = w / "m.ply"
        args = ["train", "--scene", scene, "--out", out, "--quiet", "--test-every", "0", "--eval-every", "0",
                "--densify-from", "1000", "--checkpoint-every", "4", "--iterations", "8"]
        cli(*args, cwd=w)
        r = cli(*args[:-1], "12", cwd=w)
        said = "resuming from step" in r[1] + r[2]
        return (*r[:3], f"rerun with more iterations, no --resume: {'resumed' if said else 'started from step 0'}")

    # 4. realistic bad input
    def train_scene_with(mutate):
        def f(w):
            s = copy_scene(fx, w)
            mutate(s)
            return cli("train", "--scene", s, "--out", w / "m.ply", "--iterations", "2", "--quiet", cwd=w)
        return f

    def zero_byte(s):
        sorted((s / "images").glob("*.png"))[1].write_bytes(b"")

    def folder_png(s):
        p = sorted((s / "images").glob("*.png"))[1]
        p.unlink()
        p.mkdir()

    P["train_zero_byte_image"] = train_scene_with(zero_byte)
    P["train_folder_named_png"] = train_scene_with(folder_png)

    def synth_cad(content):
        def f(w):
            cad = w / "model.glb"
            cad.write_bytes(content)
            (w / "labels.json").write_text('{"objects": {"Body": "body"}}')
            return cli("synth", "scene", "--cad", str(cad), "--labels", w / "labels.json", "--out", w / "s", "--frames", "2", "--width", "32",
                       "--height", "24", "--samples", "1", cwd=w)
        return f

    P["synth_cad_empty_glb"] = synth_cad(b"")
    P["synth_cad_garbage_glb"] = synth_cad(os.urandom(2048))

    @probe
    def train_config_wrong_type(w):
        cfg = w / "cfg.json"
        cfg.write_text('{"iterations": "lots"}')
        return cli("train", "--scene", scene, "--out", w / "m.ply", "--config", cfg, "--quiet", cwd=w)

    # 5. small things
    @probe
    def experiment_scenes_is_file(w):
        return cli("experiment", "--scenes", afile, "--detector", DETECTOR, "--out", w / "e", cwd=w, timeout=30)

    @probe
    def synth_points_per_frame_neg(w):
        return cli("synth", "scene", "--points-per-frame", "-1", "--out", w / "s", "--frames", "2", "--width", "32",
                   "--height", "24", "--samples", "1", cwd=w)

    @probe
    def rig_one_camera(w):
        from conftest import orbit_cameras

        from satsplat_addon.poses import write_transforms_json

        write_transforms_json(w / "transforms.json", orbit_cameras(1))
        r = cli("rig", "--poses", w / "transforms.json", "--out", w / "r", cwd=w)
        return (*r[:3], "names the file" if "transforms.json" in r[2] else "no file named")

    @probe
    def rig_parallel_cameras(w):
        import numpy as np

        from satsplat_addon.cameras import Camera
        from satsplat_addon.poses import write_transforms_json

        cams = [Camera(100, 100, 32, 24, 64, 48, np.eye(3), np.array([float(i), 0.0, 5.0]), f"f{i}.png")
                for i in range(4)]
        write_transforms_json(w / "transforms.json", cams)
        r = cli("rig", "--poses", w / "transforms.json", "--out", w / "r", cwd=w)
        return (*r[:3], "names the file" if "transforms.json" in r[2] else "no file named")

    @probe
    def output_file_mode(w):
        out = w / "r"
        old = os.umask(0o022)
        try:
            r = cli("render", "--model", ply, "--rig", rig, "--out", out, cwd=w)
        finally:
            os.umask(old)
        modes = sorted({oct(p.stat().st_mode & 0o777) for p in out.glob("*.png")})
        return (*r[:3], f"umask 022 -> png modes {modes}")

    return P


def run_probe(name, fn, base: Path):
    w = base / name
    w.mkdir()
    try:
        res = fn(w)
    except Exception as e:  # the probe itself broke: say so in the table
        return name, None, False, False, f"probe error: {type(e).__name__}: {e}"[:80]
    rc, out, err, *note = res
    note = note[0] if note and isinstance(note[0], str) else ""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    one = len(lines) == 1
    tb = "Traceback" in err
    if not note and lines:
        note = lines[-1][:80]
    return name, rc, one, tb, note


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="+")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    base = Path(tempfile.mkdtemp(prefix="satsplat-probe-"))
    try:
        fx = make_fixtures(base / "fixtures")
        P = probes(fx)
        names = [n for n in P if not args.only or n in args.only]
        t = time.perf_counter()
        with ThreadPoolExecutor(args.jobs) as pool:
            rows = list(pool.map(lambda n: run_probe(n, P[n], base), names))
        print("| probe | exit | one line | traceback | note |")
        print("|---|---:|---|---|---|")
        for name, rc, one, tb, note in rows:
            note = note.replace("|", "/").replace("\n", " ")
            print(f"| {name} | {rc} | {'yes' if one else 'no'} | {'YES' if tb else 'no'} | {note} |")
        print(f"\n{len(rows)} probes in {time.perf_counter() - t:.0f} s")
    finally:
        shutil.rmtree(base, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
