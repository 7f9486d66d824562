"""The INRIA rasterizer's numbers (diff-gaussian-rasterization; docs/conventions.md, "Rendering"), in one place."""

NEAR = 0.2  # view-space depth at or below which a Gaussian is culled
DILATION = 0.3  # added to both diagonal entries of the 2D covariance (pixels^2)
FRUSTUM_CLAMP = 1.3  # the Jacobian's x/z, y/z are clamped to this times tan(fov / 2)
DIVIDE_EPS = 1e-7  # INRIA's guard in the perspective divide: 1 / (w + 1e-7)
TILE = 16  # tile side in pixels
ALPHA_MAX = 0.99  # alpha = min(0.99, o exp(power))
ALPHA_MIN = 1.0 / 255.0  # smaller alphas are skipped
T_MIN = 1e-4  # a pixel stops before its transmittance would fall below this
