"""Contact sheets of the design families: one row of designs per family, for docs/synth.md.

    python tools/family_sheets.py --out docs/images [--designs 6] [--families a,b]

Each design (seeds 0..designs-1) is rendered by Cycles from a three-quarter view with the sun
behind the camera, 200x150; each family's row is written to ``OUT/family_<name>.png``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from satsplat_addon.cameras import Camera, look_at_rotation  # noqa: E402
from satsplat_addon.io.images import write_image  # noqa: E402
from satsplat_addon.synth.capture import auto_range, intrinsics_for  # noqa: E402
from satsplat_addon.synth.families import FAMILIES  # noqa: E402
from satsplat_addon.synth.lighting import Lighting  # noqa: E402
from satsplat_addon.synth.render_settings import RenderSettings  # noqa: E402
from satsplat_addon.synth.sampler import sample_design  # noqa: E402
from satsplat_addon.synth.scene_spec import TargetSpec  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="docs/images")
    ap.add_argument("--designs", type=int, default=6)
    ap.add_argument("--families", default=",".join(FAMILIES))
    args = ap.parse_args(argv)
    from satsplat_addon.blender.synth.renderer import make_renderer

    W, H = 200, 150
    settings = RenderSettings(width=W, height=H, samples=16)
    light = Lighting(sun_mode="camera", sun_azimuth_deg=30.0, sun_elevation_deg=25.0, sun_strength=5.0)
    out = Path(args.out)
    for name in args.families.split(","):
        tiles = []
        for seed in range(args.designs):
            design = sample_design(name, seed)
            centre, radius = design.bounding_sphere()
            d = np.array([1.0, -0.8, 0.55])
            pos = np.asarray(centre) + auto_range(radius, 45.0, 0.95) * d / np.linalg.norm(d)
            R = look_at_rotation(pos, centre, (0.0, 0.0, 1.0))
            cam = Camera(**intrinsics_for(W, H, 45.0), R=R, t=-R @ pos, name=f"{name}_{seed}")
            renderer = make_renderer(TargetSpec(name, seed), design, settings)
            try:
                tiles.append(renderer.render(cam, light).rgb)
            finally:
                renderer.close()
        sheet = np.concatenate(tiles, axis=1)
        write_image(out / f"family_{name}.png", sheet)
        print(f"{name}: {out / f'family_{name}.png'}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
