"""The Phong family as Mitsuba 3 plugins: normalized modified Phong (``phong``) and normalized
Blinn-Phong (``blinnphong``).

.. pluginparameters::

 * - diffuse
   - |float| or RGB list
   - kd, the diffuse albedo, linear RGB, each channel in [0, 1]. (Default: 0.5)
 * - specular
   - |float| or RGB list
   - ks, the specular albedo at normal incidence, linear RGB, in [0, 1]. (Default: 0.2)
 * - exponent
   - |float| or texture
   - alpha >= 0, the exponent (unitless; 0 = broad, 1e4 = near mirror). (Default: 30). A texture
     (a grey ``bitmap``, raw) is an exponent map: alpha = exponent_lo + (exponent_hi - exponent_lo) g
     at each hit, g the mean of the texel's channels (clamped to [0, 1])
 * - exponent_lo, exponent_hi
   - |float|
   - the range an exponent map is scaled to (Default: 0 and 1000)

All three are exposed by ``mi.traverse`` (``diffuse``, ``specular``, ``exponent``).

With n the shading normal, s the direction to the light, b the direction to the camera,
r = 2 (n . s) n - s the mirror direction of s and h = (s + b) / |s + b| the half vector:

``phong``, the modified Phong model of Lafortune and Willems (1994), normalized as in Lewis (1994):

    f(s, b) = kd / pi + ks (alpha + 2) / (2 pi) max(0, r . b)^alpha

f is reciprocal (r . b is the same for s and b swapped) and, when kd + ks <= 1, energy
conserving: the albedo is kd + ks at normal incidence and less elsewhere. The lobe is zero where
r . b <= 0, also for alpha = 0 (there it is ks / pi on the half of the hemisphere around r).

``blinnphong``, Blinn's (1977) half-vector lobe with the usual approximate normalization
(alpha + 8) / (8 pi) (Akenine-Moller et al., "Real-Time Rendering"):

    f(s, b) = kd / pi + ks (alpha + 8) / (8 pi) (n . h)^alpha

also reciprocal (h is symmetric in s and b); the normalization is approximate, so the albedo at
normal incidence is close to, not exactly, kd + ks.

Both BRDFs are one-sided like Mitsuba's ``diffuse``: zero when s or b is below the surface of
the shading frame (so the specular term is zero where n . s <= 0).

Sampling: lobe choice with sample1 -- the diffuse lobe with probability
p_d = mean(kd) / (mean(kd) + mean(ks)), else the specular lobe -- then a direction from
sample2: the diffuse lobe is cosine-weighted over the hemisphere. The ``phong`` specular lobe is
the cos^alpha lobe around the mirror direction of b (cos t = u^(1 / (alpha + 1)), density
(alpha + 1) / (2 pi) cos^alpha t over solid angle). The ``blinnphong`` one draws h from the
same cos^alpha lobe around n and reflects b about it, s = 2 (b . h) h - b, of density
(alpha + 1) / (2 pi) (n . h)^alpha / (4 b . h) over solid angle. Directions below the surface
are rejected with weight 0. ``pdf`` is the mixture p_d cos / pi + (1 - p_d) pdf_lobe and
``sample`` returns eval / pdf. With ks = 0 the sampled directions and weights are those of
``diffuse`` (the same random numbers go to the same warp).

Use::

    from validation.mitsuba.variant import use_variant
    use_variant()                          # llvm_ad_rgb, with the harness's plugins registered
    mi.load_dict({"type": "phong", "diffuse": [0.5, 0.1, 0.1], "specular": 0.3, "exponent": 50})
    mi.load_dict({"type": "blinnphong", "diffuse": 0.2, "specular": 0.5, "exponent": 200})

``mi.BSDF`` exists only once a variant is set, so the classes are built on first use, one per
variant: ``bsdf.PhongBSDF`` / ``bsdf.BlinnPhongBSDF`` (or ``bsdf_class(name)``) are the classes
for the current variant.
"""
from __future__ import annotations

import drjit as dr
import mitsuba as mi

__all__ = ["register", "bsdf_class", "PLUGINS"]   # and PhongBSDF, BlinnPhongBSDF (module __getattr__)

DEFAULTS = {"diffuse": 0.5, "specular": 0.2, "exponent": 30.0}
#: plugin name -> class name
PLUGINS = {"phong": "PhongBSDF", "blinnphong": "BlinnPhongBSDF"}

_classes: dict[str, dict[str, type]] = {}
_registered: set[str] = set()


def _color(props, name: str, plugin: str):
    """An RGB property given as a number or a 3-list, as a mi.Color3f; a texture (``bitmap``) as is."""
    v = props.get(name) if name in props else DEFAULTS[name]
    if isinstance(v, mi.Texture):
        return v
    if isinstance(v, (int, float)):
        return mi.Color3f(float(v))
    try:
        rgb = [float(v[i]) for i in range(3)]
    except Exception:  # noqa: BLE001 - textures and other objects are not supported
        raise TypeError(f"{plugin}: '{name}' must be a number or an RGB list of 3, got {v!r}") from None
    return mi.Color3f(*rgb)


def _pow(x, alpha):
    """max(0, x)^alpha, zero for x <= 0 (also for alpha = 0); no log2(0) on either branch."""
    positive = x > 0
    return dr.select(positive, dr.power(dr.select(positive, dr.minimum(x, 1.0), 1.0), alpha), 0.0)


def _cos_lobe(sample2, alpha):
    """A direction of the cos^alpha lobe around +z: cos t = u^(1 / (alpha + 1)), phi = 2 pi v."""
    cos_t = _pow(sample2.x, dr.rcp(alpha + 1))
    sin_t = dr.safe_sqrt(1 - cos_t * cos_t)
    sin_p, cos_p = dr.sincos(dr.two_pi * sample2.y)
    return mi.Vector3f(sin_t * cos_p, sin_t * sin_p, cos_t)


def _define() -> dict[str, type]:
    class PhongFamilyBSDF(mi.BSDF):
        """kd / pi + ks lobe(s, b): what the two plugins share (see the module docstring)."""

        plugin = "phong"

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.kd = _color(props, "diffuse", self.plugin)
            self.ks = _color(props, "specular", self.plugin)
            alpha = props.get("exponent", DEFAULTS["exponent"])
            self.alpha_map = alpha if isinstance(alpha, mi.Texture) else None
            if self.alpha_map is not None:
                lo, hi = float(props.get("exponent_lo", 0.0)), float(props.get("exponent_hi", 1000.0))
                if not 0 <= lo <= hi < float("inf"):
                    raise ValueError(f"{self.plugin}: expected 0 <= exponent_lo <= exponent_hi, got {lo}, {hi}")
                alpha, self.alpha_span = lo, mi.Float(hi - lo)
            alpha = float(alpha)
            if not 0 <= alpha < float("inf"):
                raise ValueError(f"{self.plugin}: 'exponent' must be a finite number >= 0, got {alpha}")
            self.alpha = mi.Float(alpha)
            self.parameters_changed([])
            diffuse = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
            glossy = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
            self.m_components = [diffuse, glossy]
            self.m_flags = diffuse | glossy

        # -- the lobe (each plugin's own) -------------------------------------------

        def _lobe(self, b, s, alpha):
            """(the specular lobe's f / ks, its sampling density over solid angle) at local b, s."""
            raise NotImplementedError

        def _sample_lobe(self, b, sample2, alpha):
            """A direction s drawn from the specular lobe's sampling density, for local b."""
            raise NotImplementedError

        def _alpha(self, si, active):
            """The exponent at the hit: the number, or lo + (hi - lo) g of the exponent map's grey g."""
            if self.alpha_map is None:
                return self.alpha
            c = self.alpha_map.eval(si, active)
            return dr.fma(self.alpha_span, dr.clip((c.x + c.y + c.z) * (1.0 / 3.0), 0.0, 1.0), self.alpha)

        # -- the model -------------------------------------------------------------

        def _weights(self, ctx, si, active):
            """Albedo weights of the enabled lobes: w_d = mean(kd), w_s = mean(ks)."""
            kd, ks = self._coefficients(ctx, si, active)
            return (kd.x + kd.y + kd.z) / 3, (ks.x + ks.y + ks.z) / 3

        def _coefficients(self, ctx, si, active):
            """(kd, ks) at the hit (a texture evaluated at its uv), a lobe the context disables counting as zero."""
            def at(c):
                return c.eval(si, active) if isinstance(c, mi.Texture) else c
            kd = at(self.kd) if ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, 0) else mi.Color3f(0)
            ks = at(self.ks) if ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 1) else mi.Color3f(0)
            return kd, ks

        def _eval_pdf(self, ctx, si, wo, active):
            """(f(s, b) cos(theta_s), pdf(s)) with b = si.wi, s = wo, both local."""
            b, s = si.wi, wo
            cos_b, cos_s = mi.Frame3f.cos_theta(b), mi.Frame3f.cos_theta(s)
            active = active & (cos_b > 0) & (cos_s > 0)
            spec, pdf_spec = self._lobe(b, s, self._alpha(si, active))
            kd, ks = self._coefficients(ctx, si, active)
            w_d, w_s = (kd.x + kd.y + kd.z) / 3, (ks.x + ks.y + ks.z) / 3

            f = kd * dr.inv_pi + ks * spec
            value = dr.select(active, f * cos_s, 0.0)

            total = w_d + w_s
            p_d = dr.select(total > 0, w_d / dr.maximum(total, 1e-30), 0.0)
            pdf = (p_d * cos_s) * dr.inv_pi
            pdf = dr.fma(1 - p_d, pdf_spec, pdf)
            pdf = dr.select(active & (total > 0), pdf, 0.0)
            return value, pdf

        def eval(self, ctx, si, wo, active=True):
            return self._eval_pdf(ctx, si, wo, active)[0]

        def pdf(self, ctx, si, wo, active=True):
            return self._eval_pdf(ctx, si, wo, active)[1]

        def eval_pdf(self, ctx, si, wo, active=True):
            return self._eval_pdf(ctx, si, wo, active)

        def sample(self, ctx, si, sample1, sample2, active=True):
            w_d, w_s = self._weights(ctx, si, active)
            total = w_d + w_s
            p_d = w_d / dr.maximum(total, 1e-30)
            active = active & (mi.Frame3f.cos_theta(si.wi) > 0) & (total > 0)
            diffuse = sample1 < p_d

            bs = dr.zeros(mi.BSDFSample3f)
            bs.wo = dr.select(diffuse, mi.warp.square_to_cosine_hemisphere(sample2),
                              self._sample_lobe(si.wi, sample2, self._alpha(si, active)))
            value, bs.pdf = self._eval_pdf(ctx, si, bs.wo, active)
            bs.eta = 1.0
            bs.sampled_component = dr.select(diffuse, mi.UInt32(0), mi.UInt32(1))
            bs.sampled_type = dr.select(diffuse, mi.UInt32(+mi.BSDFFlags.DiffuseReflection),
                                        mi.UInt32(+mi.BSDFFlags.GlossyReflection))
            ok = active & (bs.pdf > 0)
            weight = dr.select(ok, value / dr.select(ok, bs.pdf, 1.0), 0.0)
            return bs, weight

        # -- parameters ------------------------------------------------------------

        def traverse(self, callback):
            for name, value in (("diffuse", self.kd), ("specular", self.ks)):
                if not isinstance(value, mi.Texture):      # a texture's texels are its own
                    callback.put(name, value, mi.ParamFlags.Differentiable)
            if self.alpha_map is None:
                callback.put("exponent", self.alpha, mi.ParamFlags.Differentiable)

        def parameters_changed(self, keys):
            # Opaque: a new value reuses the compiled kernels instead of baking in literals.
            dr.make_opaque(*(x for x in (self.kd, self.ks, self.alpha) if not isinstance(x, mi.Texture)))

        def to_string(self):
            return (f"{type(self).__name__}[\n  diffuse = {self.kd},\n  specular = {self.ks},\n"
                    f"  exponent = {self.alpha}\n]")

    class PhongBSDF(PhongFamilyBSDF):
        """The normalized modified Phong BRDF: the lobe (alpha + 2) / (2 pi) max(0, r . b)^alpha."""

        plugin = "phong"

        def _lobe(self, b, s, alpha):
            lobe = _pow(dr.dot(mi.reflect(s), b), alpha)  # max(0, r . b)^alpha
            return (alpha + 2) * dr.inv_two_pi * lobe, (alpha + 1) * dr.inv_two_pi * lobe

        def _sample_lobe(self, b, sample2, alpha):
            return mi.Frame3f(mi.reflect(b)).to_world(_cos_lobe(sample2, alpha))

    class BlinnPhongBSDF(PhongFamilyBSDF):
        """The normalized Blinn-Phong BRDF: the lobe (alpha + 8) / (8 pi) max(0, n . h)^alpha."""

        plugin = "blinnphong"

        def _lobe(self, b, s, alpha):
            v = b + s
            length = dr.norm(v)
            h = v / dr.maximum(length, 1e-30)          # s = -b only below the surface, where f = 0
            lobe = _pow(mi.Frame3f.cos_theta(h), alpha)      # max(0, n . h)^alpha
            pdf_h = (alpha + 1) * dr.inv_two_pi * lobe
            return (alpha + 8) * (0.125 * dr.inv_pi) * lobe, pdf_h / dr.maximum(4 * dr.dot(b, h), 1e-30)

        def _sample_lobe(self, b, sample2, alpha):
            h = _cos_lobe(sample2, alpha)
            return 2 * dr.dot(b, h) * h - b

    return {"phong": PhongBSDF, "blinnphong": BlinnPhongBSDF}


def bsdf_class(name: str = "phong") -> type:
    """The class of plugin ``name`` ("phong" | "blinnphong") for the current Mitsuba variant (which must be set)."""
    variant = mi.variant()
    if variant is None:
        raise RuntimeError("validation.mitsuba.bsdf: set a Mitsuba variant first "
                           "(validation.mitsuba.variant.use_variant())")
    if variant not in _classes:
        _classes[variant] = _define()
    return _classes[variant][name]


def register() -> None:
    """Register the ``phong`` and ``blinnphong`` BSDFs for the current variant (which must be set).

    Idempotent: a second call for the same variant does nothing.
    """
    bsdf_class()
    variant = mi.variant()
    if variant in _registered:
        return
    for name, cls in _classes[variant].items():
        mi.register_bsdf(name, lambda props, cls=cls: cls(props))
    _registered.add(variant)


def __getattr__(name: str):
    for plugin, cls_name in PLUGINS.items():
        if name == cls_name:
            return bsdf_class(plugin)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
