"""``satsplat partmap``: lift a whole orbit's detections into the 3DGS model and read boxes back.

    satsplat partmap --scene SCENE --detections DETECT_OUT --out OUT [--model gaussians.ply]

DETECT_OUT is a ``satsplat detect`` output folder over the scene's images. Writes
``OUT/partmap.ply`` (the Gaussians' means with per-class probabilities, coloured by class; it
opens in Blender as a point cloud), ``OUT/detections/<frame>.json`` (the part map's boxes in
every frame, readable by ``satsplat evaluate --pred OUT``) and ``OUT/partmap.json`` (the
settings and what was lifted). ``--fuse-with DIR`` (a detect folder, e.g. at conf 0.001 for
evaluation) also writes ``OUT/fused/detections/``: each frame's own detections plus the part
map's boxes that no confident real box of the same class covers, at half their score. ``docs/partmap.md`` describes the method.
"""

from __future__ import annotations

from pathlib import Path

from .options import fraction, integer, number, positive


def register(sub) -> None:
    p = sub.add_parser("partmap", help="3D part map: whole-orbit voting of the detections in the 3DGS model",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--scene", required=True, help="scene folder (poses, images; gaussians.ply unless --model)")
    p.add_argument("--model", default=None, help="the 3DGS model (default SCENE/gaussians.ply)")
    p.add_argument("--detections", required=True, help="a `satsplat detect` output folder for the scene's images")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--conf", type=fraction, default=0.25, help="detections lifted from this confidence (default 0.25)")
    p.add_argument("--outside-weight", type=number(0.0, 1000.0), default=0.1,
                   help="weight of a pixel outside every box against a detected one (default 0.1)")
    p.add_argument("--prior", type=positive, default=0.5, help="'no part' prior in weighted pixels (default 0.5)")
    p.add_argument("--min-alpha", type=fraction, default=0.5, help="read boxes where the model covers this (default 0.5)")
    p.add_argument("--min-pixels", type=integer(1, 1_000_000, "pixels"), default=4, help="smallest part read off, in pixels (default 4)")
    p.add_argument("--fuse-with", default=None, metavar="DETECT_DIR",
                   help="also write OUT/fused: these frames' detections plus the part map's boxes they miss")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..detect.folder import read_result, result_path
    from ..detections import CLASSES
    from ..errors import SatSplatError
    from ..gaussians.ply import read_ply
    from ..io.atomic import write_json
    from ..partmap import (class_probabilities, collect_evidence, fuse_with_frame, partmap_detections,
                           write_partmap_ply)
    from ..pipeline.scene import load_scene

    from ..io.outputs import check_output_dir

    out = check_output_dir(args.out, "part-map folder")
    scene = load_scene(args.scene, model=args.model, require_images=False)
    if scene.model_path is None:
        raise SatSplatError("the scene has no 3DGS model (gaussians.ply); give --model", args.scene)
    model = read_ply(scene.model_path)
    dets = {}
    for cam in scene.poses.cameras:
        path = result_path(args.detections, cam.name)
        if path.is_file():
            dets[cam.name] = read_result(path)[1]
    if not dets:
        raise SatSplatError("no detection record for any frame of the scene (run `satsplat detect --images "
                            "SCENE/images --out DIR` first)", args.detections)
    cams = [c for c in scene.poses.cameras if c.name in dets]
    ev = collect_evidence(model, cams, dets, conf=args.conf, where=args.detections)
    probs = class_probabilities(ev, args.outside_weight, args.prior)
    readout = partmap_detections(model, scene.poses.cameras, probs, args.min_alpha, args.min_pixels)
    write_partmap_ply(out / "partmap.ply", model.means.detach().cpu().numpy(), probs)
    for cam in scene.poses.cameras:
        write_json(out / "detections" / f"{Path(cam.name).stem}.json",
                   {"format": 1, "image": cam.name, "width": cam.width, "height": cam.height, "method": "partmap",
                    "names": list(CLASSES), "detections": readout[cam.name].to_json()})
    if args.fuse_with:
        for cam in scene.poses.cameras:
            path = result_path(args.fuse_with, cam.name)
            if not path.is_file():
                raise SatSplatError(f"no detection record for frame {cam.name} to fuse with", args.fuse_with)
            fused = fuse_with_frame(read_result(path)[1], readout[cam.name], conf=args.conf)
            write_json(out / "fused" / "detections" / f"{Path(cam.name).stem}.json",
                       {"format": 1, "image": cam.name, "width": cam.width, "height": cam.height,
                        "method": "partmap+frame", "names": list(CLASSES), "detections": fused.to_json()})
    labelled = probs[:, :-1].max(axis=1) > probs[:, -1]
    write_json(out / "partmap.json", {
        "scene": str(scene.root), "model": str(scene.model_path), "detections": str(args.detections),
        "settings": {"conf": args.conf, "outside_weight": args.outside_weight, "prior": args.prior,
                     "min_alpha": args.min_alpha, "min_pixels": args.min_pixels},
        "evidence": ev.to_json(),
        "gaussians_per_class": {c: int(((probs.argmax(1) == k) & labelled).sum()) for k, c in enumerate(CLASSES)},
    })
    n_boxes = sum(len(d) for d in readout.values())
    print(f"part map: {ev.frames} frames lifted ({ev.frames_with_boxes} with boxes), {int(labelled.sum())} of "
          f"{len(probs)} Gaussians labelled; {n_boxes} boxes over {len(readout)} frames -> {out}")
    return 0
