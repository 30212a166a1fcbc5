"""The Phong reflection model, term by term: ambient, diffuse, specular, in two forms.

Notation: n unit normal, s unit direction to the light, b unit direction to the camera,
r = 2 (n . s) n - s the mirror direction of s, alpha the Phong exponent, E the irradiance a
light delivers to a surface facing it (W/m^2), I a light's number taken as is (classic).

Physical (normalized modified Phong, Lafortune and Willems 1994), radiance in W/(m^2 sr):

    ambient  = ka La
    diffuse  = kd / pi                              * E max(0, n . s)
    specular = ks (alpha + 2) / (2 pi) max(0, r . b)^alpha * E max(0, n . s)

Classic (the lecture's equation, unitless):

    ambient  = ra Ia
    diffuse  = rd I max(0, n . s)
    specular = rs I max(0, r . b)^alpha,  zero where n . s <= 0

max(0, r . b)^alpha is taken as 0 wherever r . b <= 0, also for alpha = 0 (so 0^0 never arises),
and the base is clamped to [0, 1] so that pow never sees a negative or > 1 argument.
The functions work on Dr.Jit arrays (Float, Array3f) of any backend.
"""
from __future__ import annotations

import math

import drjit as dr

INV_PI = 1.0 / math.pi
INV_TWO_PI = 0.5 / math.pi


def mirror(n, s):
    """r = 2 (n . s) n - s."""
    return 2.0 * dr.dot(n, s) * n - s


def lobe(r, b, alpha):
    """max(0, r . b)^alpha, with the base clamped to [0, 1] and 0 where r . b <= 0."""
    rb = dr.clip(dr.dot(r, b), 0.0, 1.0)
    return dr.select(rb > 0.0, dr.power(dr.maximum(rb, 1e-30), alpha), 0.0)


def ambient(ka, La):
    return ka * La


def diffuse(kd, E, n_dot_s, model: str):
    cos = dr.maximum(n_dot_s, 0.0)
    if model == "physical":
        return kd * (INV_PI * cos) * E
    return kd * cos * E


def specular(ks, alpha, E, n, s, b, n_dot_s, model: str):
    lit = n_dot_s > 0.0
    spec = lobe(mirror(n, s), b, alpha)
    if model == "physical":
        w = (alpha + 2.0) * INV_TWO_PI * spec * dr.maximum(n_dot_s, 0.0)
    else:
        w = spec
    return ks * dr.select(lit, w, 0.0) * E
