"""The scene model (format version 1): frozen dataclasses, the names a field may take, and the limits.

Units are metres, degrees and linear Rec. 709 RGB (radiometric quantities in W, m and sr, as each
field says). A scene is immutable and hashable, so renderers may cache what they derive from it.
:mod:`phong.loader` builds a :class:`Scene` from a TOML file and refuses anything outside the
limits below with a :class:`SceneError` that names the file and the key path (``light[2].cutoff``);
the command-line tools check their flags against the same limits. The file format itself is
documented in README.md ("The scene format").
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

Vec3 = tuple[float, float, float]
Color = tuple[float, float, float]

SHADINGS = ("flat", "gouraud", "phong")
MODELS = ("physical", "classic", "blinn-phong", "blinn-classic")
#: the models whose lights deliver irradiance E (W/m^2) and whose BRDF is normalized; the others take a
#: light's number as is (the lecture's unitless equation)
PHYSICAL_MODELS = ("physical", "blinn-phong")
#: the specular lobe of each model: around the mirror direction r ("phong") or the half vector h ("blinn-phong")
MODEL_LOBE = {"physical": "phong", "classic": "phong", "blinn-phong": "blinn-phong", "blinn-classic": "blinn-phong"}
LOBES = ("phong", "blinn-phong")
#: how a material becomes the model's coefficients: phong.materials' mapping, or the harness's fit
PHONG_PARAMETERS = ("mapped", "fitted")
DIELECTRICS = ("dielectric", "thindielectric", "roughdielectric")
BSDFS = ("phong", "diffuse", "roughplastic", "roughconductor") + DIELECTRICS + ("principled",)
SHAPES = ("sphere", "plane", "box", "cylinder", "torus", "mesh")
NORMALS = ("smooth", "face", "analytic")
#: where a mesh's materials come from: the object's ``material``, or the file's own (OBJ + MTL)
MATERIAL_SOURCES = ("scene", "file")
DISTRIBUTIONS = ("beckmann", "ggx")
INTEGRATORS = ("auto", "direct", "path", "volpath")

# The loader's limits, inclusive. They keep a scene renderable (image buffers, kernel sizes, float32
# arithmetic), not physically plausible.
MAX_IMAGE_SIZE = 16384          # pixels per side (camera.width / height, --width / --height)
MAX_SUPERSAMPLE = 16            # k of the k x k samples per pixel ([render] supersample, --supersample)
MIN_FOV = 0.01                  # degrees: tan(fov / 2) and its reciprocal stay well inside float32
MAX_FOV = 179.0                 # degrees, vertical field of view
MAX_SPP = 1 << 20               # [reference] spp and max_spp
#: [reference] spp = "auto": render in batches until the reference is precise enough (validation.mitsuba.auto_spp)
AUTO_SPP = "auto"
DEFAULT_MAX_SPP = 16384         # [reference] max_spp: where an "auto" reference stops when it is not precise yet
MAX_REFERENCE_DEPTH = 1024      # [reference] max_depth, as Mitsuba counts a path's depth
MIN_SHADOW_RESOLUTION = 8       # texels per side of a shadow map ([shadows] resolution, area_resolution)
MAX_SHADOW_RESOLUTION = 8192    # [shadows] resolution
MAX_AREA_RESOLUTION = 4096      # [shadows] area_resolution: a cube map per area-light sample
MAX_SHADOW_BIAS = 1e6           # texels ([shadows] bias, slope_bias)
MAX_PCF = 15                    # [shadows] pcf: the filter is pcf x pcf texels
MAX_EXPONENT = 1e6              # Phong exponent alpha
#: microfacet roughness a: the mapped Phong exponent 2 / a^2 - 2 stays <= MAX_EXPONENT (a^2 never underflows)
MIN_ROUGHNESS = 1.5e-3
MAX_IOR = 10.0                  # roughplastic / dielectric ior; it must also be > 1
#: ior of a dielectric with an interior medium: the dipole's diffuse Fresnel reflectance F_dr (a fit
#: for eta up to about 3) reaches 1 near 3.85, where its A = (1 + F_dr) / (1 - F_dr) has a pole
MAX_MEDIUM_IOR = 3.0
MIN_CUTOFF = 0.01               # degrees, spot cone half-angle: its shadow map's tan(cutoff) stays inside float32
MAX_CUTOFF = 90.0               # degrees, spot cone half-angle
MAX_AREA_SAMPLES = 4096         # samples of one area or sphere light
MAX_MEDIUM_COEFFICIENT = 1e9    # 1/m, sigma_a and sigma_s of a [[medium]] (a mean free path of 1 nm)
MAX_MEDIUM_SCALE = 1e6          # [[medium]] scale of a preset; it must also be > 0
MAX_ANISOTROPY = 0.999          # |g| of a [[medium]]'s Henyey-Greenstein phase function; |g| < 1
MAX_SPHERE_SUBDIVISIONS = 8     # icosphere level: 20 * 4^8 = 1.3 million triangles
MAX_SUBDIVISIONS = 10           # every other primitive's tessellation level
MAX_MAGNITUDE = 1e30            # |x| of any number, so that float() of a TOML integer cannot overflow
MAX_LENGTH = 1e12               # metres, positions and sizes: squared, a length stays far inside float32 (3.4e38)
#: W/m^2/sr: a light's value (I, E, or pi L for an area, sphere or ambient light) times the largest peak
#: reflectance of the scene's materials (phong.loader); squared (the reference's second moment), it stays
#: inside float32
MAX_RADIANCE = 1e18


class SceneError(ValueError):
    """A scene file is malformed; the message names the file and the key."""

    def __init__(self, file: str | Path | None, key: str, message: str):
        self.file, self.key, self.detail = (str(file) if file else "<scene>"), key, message
        text = f"{self.file}: {key}: {message}" if key else f"{self.file}: {message}"
        super().__init__(one_line(text))


def one_line(text: str) -> str:
    """``text`` with control and line-breaking characters escaped, so a message is one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


# --------------------------------------------------------------------------- the model

#: the reconstruction filters of phong.film (Mitsuba's names)
PIXEL_FILTERS = ("box", "tent", "gaussian")


@dataclass(frozen=True)
class PixelFilter:
    """How a pixel's value is reconstructed from the samples around it (phong.film): ``box`` (the
    mean of the pixel's own samples), ``tent`` of ``radius`` pixels, or ``gaussian`` of standard
    deviation ``stddev`` pixels (cut off at 4 stddev), as Mitsuba's ``rfilter`` plugins."""
    name: str = "box"
    radius: float = 1.0                # tent
    stddev: float = 0.5                # gaussian


@dataclass(frozen=True)
class Camera:
    """Look-at camera: a pinhole (``projection`` "perspective", ``fov`` the vertical field of view in
    degrees) or "orthographic" (parallel rays along the view; ``half_height`` the half extent of the
    image's height in metres, its width's half_height W / H; ``fov`` unused). ``shift``: the principal
    point's offset from the image's centre in fractions of its width and height (Mitsuba's
    ``principal_point_offset_x`` / ``_y``; perspective only); ``filter``: the film's reconstruction
    filter. A TOML scene's camera has neither (a centred box-filtered pinhole); a translated scene's may."""
    eye: Vec3 = (0.0, 0.0, 4.0)
    target: Vec3 = (0.0, 0.0, 0.0)
    up: Vec3 = (0.0, 1.0, 0.0)
    fov: float = 40.0
    width: int = 256
    height: int = 256
    projection: str = "perspective"
    half_height: float = 1.0
    shift: tuple[float, float] = (0.0, 0.0)
    filter: PixelFilter = PixelFilter()

    @property
    def ortho(self) -> bool:
        return self.projection == "orthographic"


@dataclass(frozen=True)
class RenderSettings:
    shading: str = "phong"
    model: str = "physical"
    supersample: int = 1
    phong_parameters: str = "mapped"


@dataclass(frozen=True)
class ReferenceSettings:
    """``[reference]``: ``spp`` a number of samples per pixel, or "auto" (batches until the harness's
    agreement test, given the reference's standard errors, detects a 2 % change of kd with power 0.99;
    at most ``max_spp``)."""
    spp: int | str = AUTO_SPP
    integrator: str = "auto"
    max_depth: int | None = None       # None: the rule of validation/mitsuba/scene.py (8 for direct-lit scenes)
    max_spp: int = DEFAULT_MAX_SPP

    @property
    def auto(self) -> bool:
        return self.spp == AUTO_SPP

    def spp_or(self, otherwise: int) -> int:
        """The fixed spp, or ``otherwise`` for an "auto" reference (where a use needs one number)."""
        return int(otherwise) if self.auto else int(self.spp)


@dataclass(frozen=True)
class EffectOverrides:
    """``[effects]``: None means "infer from the scene" (phong/effects.py)."""
    shadows: bool | None = None
    indirect: bool | None = None
    specular: bool | None = None
    ambient: bool | None = None
    transmission: bool | None = None
    subsurface: bool | None = None


@dataclass(frozen=True)
class ShadowSettings:
    """``[shadows]``: the native renderer's shadow maps (phong/shadows.py).

    Biases are in texels, so they scale with the map: a texel's world size at depth z is
    2 z tan(fov / 2) / resolution (perspective) or 2 h / resolution (orthographic)."""
    resolution: int = 1024             # texels per side of a spot / directional map or cube face
    area_resolution: int = 256         # per area-light sample (a cube map each)
    bias: float = 1.0                  # constant depth bias, texels
    slope_bias: float = 2.0            # slope-scaled bias, texels x tan(theta)
    pcf: int = 3                       # percentage-closer filter: pcf x pcf texels, odd


@dataclass(frozen=True)
class Medium:
    """A homogeneous participating medium (``[[medium]]``), the interior of a dielectric.

    sigma_a, sigma_s: absorption and scattering coefficients, 1/m, per RGB channel; g: the mean
    cosine of the Henyey-Greenstein phase function, in (-1, 1). A ``preset`` names a row of
    Jensen et al.'s measured table (:mod:`phong.media`); the coefficients are then that row's
    times ``scale``, with g = 0."""
    name: str
    sigma_a: Color
    sigma_s: Color
    g: float = 0.0
    preset: str | None = None
    scale: float = 1.0

    @property
    def sigma_t(self) -> Color:
        return tuple(a + s for a, s in zip(self.sigma_a, self.sigma_s, strict=True))


@dataclass(frozen=True)
class Material:
    """A material as the scene file states it; :mod:`phong.materials` maps it to Phong terms."""
    name: str
    bsdf: str = "phong"
    diffuse: Color = (0.5, 0.5, 0.5)
    specular: Color = (0.0, 0.0, 0.0)
    exponent: float = 1.0
    ambient: Color | None = None
    alpha: float = 0.1                 # microfacet roughness (roughplastic / roughconductor)
    distribution: str = "beckmann"
    ior: float = 1.49
    conductor: str | None = None       # Mitsuba's conductor names, e.g. "Au"
    eta: Color | None = None
    k: Color | None = None
    interior: Medium | None = None     # a dielectric's interior medium (``interior = "NAME"``)
    metallic: float = 0.0              # principled (glTF's metallic-roughness): in [0, 1]
    roughness: float = 0.5             # principled: perceptual roughness in [0, 1] (GGX alpha = roughness^2)
    # textures (phong.textures.TextureMap): the colour of diffuse / specular / ambient above is then the
    # texture's mean, what every part of the harness that cannot see texels takes
    diffuse_map: object = None
    specular_map: object = None
    ambient_map: object = None
    # a grey map of the exponent (phong): alpha = lo + (hi - lo) g at a texel of grey value g;
    # ``exponent`` above is then that of the map's mean grey
    exponent_map: object = None
    exponent_range: tuple[float, float] | None = None

    @property
    def textured(self) -> bool:
        return any(t is not None for t in (self.diffuse_map, self.specular_map, self.ambient_map, self.exponent_map))

    @property
    def untextured(self) -> "Material":
        """The material with each texture replaced by its mean colour (what a fit sees)."""
        return (replace(self, diffuse_map=None, specular_map=None, ambient_map=None, exponent_map=None,
                        exponent_range=None) if self.textured else self)

    @property
    def transmissive(self) -> bool:
        """A dielectric with nothing inside it: light passes through (glass, water)."""
        return self.bsdf in DIELECTRICS and self.interior is None


@dataclass(frozen=True)
class Transform:
    """Applied to an object as scale, then rotate (about ``axis`` by ``angle`` degrees), then translate."""
    translate: Vec3 = (0.0, 0.0, 0.0)
    axis: Vec3 = (0.0, 1.0, 0.0)
    angle: float = 0.0
    scale: Vec3 = (1.0, 1.0, 1.0)

    @property
    def is_identity(self) -> bool:
        return self == Transform()


@dataclass(frozen=True, eq=False)
class MeshArrays:
    """A triangle mesh given as arrays, in world space (a scene translated from another format:
    the vertices, normals and faces as that format's own loader read them). Compared and hashed by
    identity, so a Scene holding one stays hashable."""
    positions: object                  # (V, 3) float64
    faces: object                      # (F, 3) int32
    normals: object | None = None      # (V, 3) unit, or None: the face normals


@dataclass(frozen=True)
class Object:
    """One shape. Fields that a shape does not use keep their defaults."""
    shape: str
    material: str
    normals: str = "smooth"
    center: Vec3 = (0.0, 0.0, 0.0)
    radius: float = 1.0                # sphere, cylinder
    subdivisions: int = 3              # tessellation level of a primitive
    normal: Vec3 = (0.0, 1.0, 0.0)     # plane
    size: tuple[float, ...] = (1.0, 1.0)   # plane [w, h]; box [x, y, z]
    height: float = 1.0                # cylinder, along +y
    major_radius: float = 1.0          # torus, in the xz plane
    minor_radius: float = 0.25
    file: Path | None = None           # mesh, resolved against the scene file
    part: str | None = None            # mesh: only the faces of this material of the file (OBJ + MTL)
    transform: Transform = field(default_factory=Transform)
    name: str = ""
    arrays: MeshArrays | None = None   # mesh: its triangles given, not read from ``file``


@dataclass(frozen=True)
class PointLight:
    position: Vec3
    intensity: Color                   # W/sr
    type: str = "point"


@dataclass(frozen=True)
class DirectionalLight:
    direction: Vec3                    # unit; where the light travels
    irradiance: Color                  # W/m^2 on a surface facing the light
    type: str = "directional"


@dataclass(frozen=True)
class SpotLight:
    position: Vec3
    target: Vec3
    intensity: Color                   # W/sr on the axis
    cutoff: float                      # degrees
    beam: float                        # degrees
    type: str = "spot"


@dataclass(frozen=True)
class AreaLight:
    shape: str                         # rectangle | disk
    center: Vec3
    normal: Vec3                       # unit; the side that emits
    radiance: Color                    # W/m^2/sr
    size: tuple[float, float] = (1.0, 1.0)
    radius: float = 0.5
    samples: int = 16
    type: str = "area"

    @property
    def area(self) -> float:
        return self.size[0] * self.size[1] if self.shape == "rectangle" else math.pi * self.radius ** 2


@dataclass(frozen=True)
class SphereLight:
    """A sphere emitting radiance L outwards from every point of its surface."""
    center: Vec3
    radius: float                      # m, > 0
    radiance: Color                    # W/m^2/sr
    samples: int = 16
    type: str = "sphere"

    @property
    def area(self) -> float:
        return 4.0 * math.pi * self.radius ** 2


Light = PointLight | DirectionalLight | SpotLight | AreaLight | SphereLight


@dataclass(frozen=True)
class Ambient:
    radiance: Color                    # uniform environment, W/m^2/sr


@dataclass(frozen=True)
class Source:
    """Where a scene came from: ``format`` "toml" (this format) or another that a registered scene
    loader translated (e.g. "mitsuba-xml"), its ``file``, and the ``defines`` (KEY, VALUE) it was
    loaded with."""
    format: str = "toml"
    file: Path | None = None
    defines: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class Approximation:
    """What the native side draws instead of a part of a translated scene: the ``object`` (an element
    of the source file), its ``plugin``, what the ``native`` side does and the ``reason``."""
    object: str
    plugin: str
    native: str
    reason: str

    def as_dict(self) -> dict:
        return {"object": self.object, "plugin": self.plugin, "native": self.native, "reason": self.reason}


@dataclass(frozen=True)
class Scene:
    name: str
    camera: Camera
    materials: tuple[Material, ...]
    objects: tuple[Object, ...]
    lights: tuple[Light, ...] = ()
    ambient: Ambient | None = None
    render: RenderSettings = field(default_factory=RenderSettings)
    reference: ReferenceSettings = field(default_factory=ReferenceSettings)
    effects: EffectOverrides = field(default_factory=EffectOverrides)
    shadows: ShadowSettings = field(default_factory=ShadowSettings)
    description: str = ""
    path: Path | None = None
    media: tuple[Medium, ...] = ()
    warnings: tuple[str, ...] = ()     # one-line notes on what was read but not used (phong.objmtl)
    source: Source = field(default_factory=Source)
    approximations: tuple[Approximation, ...] = ()

    @property
    def spectral(self) -> bool:
        """Whether any colour of the scene stands for a spectrum (phong.spectra): its truth is spectral."""
        colours = [getattr(x, k, None) for x in (*self.materials, *self.lights, self.ambient)
                   for k in ("diffuse", "specular", "ambient", "eta", "k", "intensity", "irradiance", "radiance")]
        return any(getattr(c, "spectrum", None) is not None for c in colours)

    def material(self, name: str) -> Material:
        for m in self.materials:
            if m.name == name:
                return m
        raise KeyError(name)
