"""What a structure-from-motion run achieved: registration, reprojection, tracks and, when the
true poses are known (synthetic scenes), the pose errors after a similarity alignment.

``compare_to_truth(got, truth)`` aligns the estimated camera centres to the true ones with the
least-squares similarity of Umeyama (1991) and reports, per registered image, the centre error
as a percentage of the *spread* of the true centres (their RMS distance from their mean, i.e.
the orbit radius for a circle) and the rotation error in degrees (the angle of
``R_true R_aligned^T``). ``find_truth(images)`` looks beside an image folder for a scene with
true poses (``scene.json`` + ``sparse/0`` or ``transforms.json``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SatSplatError
from ..io.atomic import write_text
from .sfm_geometry import rotation_angle_deg
from .types import PoseSet

REPORT_NAME = "sfm_report.json"


def umeyama(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Similarity (s, R, t) minimising sum |s R src_i + t - dst_i|^2."""
    src, dst = np.asarray(src, np.float64), np.asarray(dst, np.float64)
    if len(src) < 3:
        raise SatSplatError(f"a similarity alignment needs at least 3 cameras, got {len(src)}")
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    U, S, Vt = np.linalg.svd(b.T @ a / len(src))
    D = np.eye(3)
    D[2, 2] = np.sign(np.linalg.det(U @ Vt)) or 1.0
    R = U @ D @ Vt
    var = (a ** 2).sum(1).mean()
    if var <= 0:
        raise SatSplatError("the estimated camera centres coincide: no similarity alignment")
    s = float(np.trace(np.diag(S) @ D) / var)
    return s, R, mu_d - s * R @ mu_s


# a loop closed on fewer Sim3 inlier tracks than this is weak: the two measured orbits below it were
# bent by 2-3 % (design 777: 77, Sentinel-6: 14), the two above it were not (445, 473)
WEAK_LOOP_INLIERS = 100


@dataclass
class TruthErrors:
    compared: int
    centre_median_pct: float
    centre_max_pct: float
    rotation_median_deg: float
    rotation_max_deg: float
    spread: float
    per_image: dict = field(default_factory=dict)  # name -> [centre %, rotation deg]


def compare_to_truth(got: PoseSet, truth: PoseSet) -> TruthErrors:
    ref = {c.name: c for c in truth.cameras}
    cams = [c for c in got.cameras if c.name in ref]
    if len(cams) < 3:
        raise SatSplatError(f"only {len(cams)} registered images have a true pose (names must match)", truth.source)
    all_true = truth.centers()
    spread = float(np.sqrt(((all_true - all_true.mean(0)) ** 2).sum(1).mean()))
    src = np.array([c.center for c in cams])
    dst = np.array([ref[c.name].center for c in cams])
    s, R, t = umeyama(src, dst)
    centre = np.linalg.norm(s * src @ R.T + t - dst, axis=1) / spread * 100.0
    # world_est = (R^T (x_true - t)) / s  ->  camera rotation in the true frame: R_est R^T
    rot = np.array([rotation_angle_deg(ref[c.name].R, c.R @ R.T) for c in cams])
    return TruthErrors(len(cams), float(np.median(centre)), float(centre.max()), float(np.median(rot)),
                       float(rot.max()), spread,
                       {c.name: [round(float(e), 4), round(float(r), 4)] for c, e, r in zip(cams, centre, rot)})


def find_truth(images: Path) -> Path | None:
    """A synthetic scene's true poses beside ``images`` (its parent with scene.json), else None."""
    root = Path(images).resolve().parent
    if not (root / "scene.json").is_file():
        return None
    for cand in (root / "sparse" / "0", root / "transforms.json"):
        if cand.exists():
            return cand
    return None


@dataclass
class SfmReport:
    images: int
    registered: int
    unregistered: list
    models: list  # registered images per model found, largest first
    points: int
    mean_reprojection_error_px: float
    track_length_mean: float
    track_length_median: float
    track_length_max: int
    seconds: float
    settings: dict
    truth: str | None = None
    errors: TruthErrors | None = None
    priors: str | None = None
    mapping: dict | None = None  # the mapper's own account (orbit mapper: seed, loop closure, dropped frames)
    photometric: dict | None = None  # photometric pose refinement's account (steps, time, errors before it)

    def to_json(self) -> str:
        import json

        return json.dumps(asdict(self), indent=2)

    def write(self, folder: Path) -> Path:
        return write_text(Path(folder) / REPORT_NAME, self.to_json() + "\n")

    def summary(self) -> str:
        lines = [f"registered {self.registered} of {self.images} images"
                 + (f" (models: {', '.join(map(str, self.models))})" if len(self.models) > 1 else "")
                 + f", {self.points} points, mean reprojection error {self.mean_reprojection_error_px:.3f} px, "
                   f"track length mean {self.track_length_mean:.2f} / max {self.track_length_max}, "
                   f"{self.seconds:.0f} s"]
        closure = (self.mapping or {}).get("loop_closure")
        if closure and closure.get("closed"):
            lines[0] += (f"; loop closed ({closure['common_tracks']} tracks seen at both ends, drift "
                         f"{closure['rotation_deg']:.2f} deg, scale {closure['scale']:.4f})")
        elif closure and closure.get("reason") != "open orbit":
            lines[0] += ("; the loop was NOT closed (drift along the orbit is uncorrected: the poses may bend; "
                         f"{closure.get('reason', 'too few tracks seen at both ends')})")
        predicted = (self.mapping or {}).get("predicted_registrations")
        if predicted:
            lines[0] += (f"; {len(predicted)} frames placed by constant motion where PnP failed "
                         f"({', '.join(map(str, predicted))}: the least certain poses)")
        weak = closure and closure.get("closed") and closure.get("inliers", WEAK_LOOP_INLIERS) < WEAK_LOOP_INLIERS
        if (weak or predicted) and (not self.photometric or self.photometric.get("rounds", 1) < 2):
            why = (f"the loop closed on only {closure['inliers']} inlier tracks" if weak
                   else "some frames were placed by constant motion")
            how = ("a second round (--photometric-rounds 2) may take out more of it (as long again)"
                   if self.photometric else "--refine-photometric 3000 --photometric-rounds 2 reduces such a bend "
                                             "(5-15 minutes on 2 CPU cores)")
            lines.append(f"note: {why}, so the orbit may be bent by a percent or more of its size; {how}; "
                         "docs/sfm.md")
        ph = self.photometric
        if ph:
            how = f" x {ph['rounds']} rounds" if ph.get("rounds", 1) > 1 else ""
            how += f", {ph['modes']} orbit modes" if ph.get("modes") else ""
            how += f", corrections smoothed over {ph['smooth_frames']:g} frames" if ph.get("smooth_frames") else ""
            how += (f" ({ph['pass_smooth_frames']:g} during the rounds)" if ph.get("smooth_frames")
                    else f", each pass's changes smoothed over {ph['pass_smooth_frames']:g} frames") \
                if ph.get("pass_smooth_frames") else ""
            how += f" at rate {ph['rate']:g}" if ph.get("rate") is not None else ""
            if ph.get("silhouette_weight") is not None:
                how += f", silhouette weight {ph['silhouette_weight']:g}"
            lines.append(f"photometric pose refinement: {ph['iterations']} steps{how} through a 3DGS model "
                         f"({ph['gaussians']} Gaussians), {ph['seconds']:.0f} s; corrections median "
                         f"{ph['correction_deg_median']:.2f} deg / max {ph['correction_deg_max']:.2f} deg")
            b = ph.get("errors_before")
            if b:
                lines.append(f"before it: centre error median {b['centre_median_pct']:.2f} % / max "
                             f"{b['centre_max_pct']:.2f} %, rotation median {b['rotation_median_deg']:.2f} deg / max "
                             f"{b['rotation_max_deg']:.2f} deg")
        if self.errors is not None:
            e = self.errors
            lines.append(f"against the true poses{', after it' if ph else ''} ({e.compared} images, similarity-aligned): "
                         f"centre error median "
                         f"{e.centre_median_pct:.2f} % / max {e.centre_max_pct:.2f} % of the centres' spread, "
                         f"rotation median {e.rotation_median_deg:.2f} deg / max {e.rotation_max_deg:.2f} deg")
        return "\n".join(lines)


def track_stats(track_lengths) -> tuple[float, float, int]:
    t = np.asarray(list(track_lengths), dtype=np.float64)
    if t.size == 0:
        return 0.0, 0.0, 0
    return float(t.mean()), float(np.median(t)), int(t.max())
