"""The INRIA rasterizer's numbers (diff-gaussian-rasterization; docs/conventions.md, "Rendering"), in one place."""

NEAR = 0.2  # view-space depth at or below which a Gaussian is culled
DILATION = 0.3  # added to both diagonal entries of the 2D covariance (pixels^2)
FRUSTUM_CLAMP = 1.3  # the Jacobian's x/z, y/z are clamped to this times tan(fov / 2)
DIVIDE_EPS = 1e-7  # INRIA's guard in the perspective divide: 1 / (w + 1e-7)
TILE = 16  # tile side in pixels
ALPHA_MAX = 0.99  # alpha = min(0.99, o exp(power))
ALPHA_MIN = 1.0 / 255.0  # smaller alphas are skipped
T_MIN = 1e-4  # a pixel stops before its transmittance would fall below this

# Real spherical-harmonics constants, degree 0..3, with INRIA's signs (sh_utils.py / computeColorFromSH).
SH_C0 = 0.28209479177387814
SH_C1 = 0.4886025119029199
SH_C2 = (1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792, 0.5462742152960396)
SH_C3 = (-0.5900435899266435, 2.890611442640554, -0.4570457994644658, 0.3731763325901154,
         -0.4570457994644658, 1.445305721320277, -0.5900435899266435)

# Slack on the block/tile cull tests, relative and absolute (on the bound 2 ln(255 o) and on pixel
# distances); float rounding in them is orders of magnitude smaller.
CULL_MARGIN_REL = 1e-3
CULL_MARGIN_ABS = 1e-2
