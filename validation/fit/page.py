"""The pictures and pages of the fits and the atlas: matplotlib figures (validation.publish: PNG for
the page, PDF and SVG beside it, in the figure style in use), Jinja2 pages that open from disk (no
server, no network; the report's style sheet inlined).

    DIR/fit.html                      per material: its parameters and errors, the figures
    DIR/fit/<material>_lobes.png      polar plots of y = f cos(theta_o) in the plane of incidence at
                                      theta_i = 0, 30, 60, 80 degrees: the BSDF, the mapped and the
                                      fitted Phong, the fitted Blinn-Phong; radius ln(1 + y), the
                                      metric's own scale
    DIR/fit/<material>_residuals.png  ln(1 + y_model) - ln(1 + y_true) over (theta_h, theta_d) at
                                      phi_d = 90 degrees (Rusinkiewicz's half / difference angles):
                                      red where the model is brighter. theta_h = 0 is the specular
                                      peak, theta_d -> 90 grazing (the Fresnel rise), the far
                                      corner the off-specular region
    ATLAS/index.html, ATLAS/atlas_*.png   the atlas (validation.fit.atlas)

The page templates are validation/fit/templates/; the style sheet is the report's
(validation/report/templates/style.css, read as a file, so that this package does not import the
report, which sits above the ladder that uses the fits).
"""
from __future__ import annotations

import math
from pathlib import Path

import jinja2
import matplotlib
import numpy as np

from phong.image import srgb
from validation.fit import directions, objective
from validation.publish import figures, html, numbers
from validation.publish.style import STYLES as FIGURE_STYLES
from validation.store import write_text

__all__ = ["lobe_figure", "residual_figure", "write_fit_page", "atlas_figure", "write_atlas_page", "INCIDENCE"]

TEMPLATES = Path(__file__).parent / "templates"
REPORT_TEMPLATES = Path(__file__).resolve().parents[1] / "report" / "templates"
INCIDENCE = (0.0, 30.0, 60.0, 80.0)
#: curve styles: truth, the mapping, the fits
STYLES = {"truth": dict(color="black", lw=2.0, label="the BSDF (Mitsuba)"),
          "phong mapped": dict(color="#4c78a8", lw=1.3, ls="--", label="Phong, mapped"),
          "phong fitted": dict(color="#f58518", lw=1.5, label="Phong, fitted"),
          "blinn-phong mapped": dict(color="#54a24b", lw=1.1, ls=":", label="Blinn-Phong, mapped"),
          "blinn-phong fitted": dict(color="#54a24b", lw=1.5, ls="-.", label="Blinn-Phong, fitted")}
Y_WEIGHTS = np.array([0.2126, 0.7152, 0.0722])


SCREEN_WIDTH = FIGURE_STYLES["screen"].width     # inches: the figures' sizes below are the screen style's


def _subplots(nrows, ncols, width: float, height: float, margins: dict, **kw):
    """figures.subplots sized in the screen style's inches (another style scales them); ``margins``
    (subplots_adjust's fractions) only where the style does not lay the figure out itself."""
    fig, axes = figures.subplots(nrows, ncols, height=height, width=width / SCREEN_WIDTH, **kw)
    if fig.get_layout_engine() is None:
        fig.subplots_adjust(**margins)
    return fig, axes


def _curves(fits: dict, b, s, y_true) -> dict:
    """name -> (n, 3) y of the truth and of each model ("phong mapped", ...) at the pairs (b, s)."""
    out = {"truth": y_true}
    for lobe, fit in fits.items():
        g = objective.geometry(b, s, lobe)
        for which in ("mapped", "fitted"):
            p = getattr(fit, which)
            out[f"{lobe} {which}"] = objective.model_values(g, p.kd, p.ks, p.alpha)
    return out


def lobe_figure(path: Path, title: str, fits: dict, truth) -> None:
    """Polar plots at the INCIDENCE angles (module docstring); ``truth(b, s)`` evaluates the BSDF."""
    fig, axes = _subplots(1, len(INCIDENCE), 3.1 * len(INCIDENCE), 2.8,
                          dict(left=0.02, right=0.98, bottom=0.1, top=0.8, wspace=0.08),
                          subplot_kw={"projection": "polar"})
    for ax, theta_i in zip(axes, INCIDENCE, strict=True):
        b, s, theta_o = directions.plane_pairs(theta_i)
        curves = _curves(fits, b, s, truth(b, s))
        rmax = 0.0
        for name, y in curves.items():
            r = np.log1p(np.maximum(y, 0.0) @ Y_WEIGHTS)
            rmax = max(rmax, float(r.max()))
            if name in STYLES:
                ax.plot(np.radians(theta_o), r, **STYLES[name])
        rmax = rmax * 1.08 or 1.0
        ax.plot([math.radians(theta_i)] * 2, [0, rmax], color="#999", lw=0.8)
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(-1)
        ax.set_thetamin(-90)
        ax.set_thetamax(90)
        ax.set_rlim(0, rmax)
        ax.set_rticks([round(x, 2) for x in np.linspace(0, rmax, 4)[1:-1]])
        ax.set_rlabel_position(-75)
        ax.tick_params(labelsize=6.5)
        ax.set_title(f"θi = {theta_i:g}°", fontsize=9, pad=2)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=7.5, frameon=False)
    fig.suptitle(f"{title}: ln(1 + f cos θo) in the plane of incidence (luminance; grey: to the camera)",
                 fontsize=9.5)
    figures.save(fig, path)


def residual_figure(path: Path, title: str, fits: dict, truth, n: int = 90) -> float:
    """Residual maps over (theta_h, theta_d) (module docstring); returns the colour scale's limit."""
    b, s, th, td, valid = directions.rusinkiewicz_pairs(n, n)
    curves = _curves(fits, b[valid.ravel()], s[valid.ravel()], truth(b[valid.ravel()], s[valid.ravel()]))
    t = np.log1p(np.maximum(curves.pop("truth"), 0.0))
    maps = {}
    for name, y in curves.items():
        m = np.full(valid.size, np.nan)
        m[valid.ravel()] = (np.log1p(np.maximum(y, 0.0)) - t).mean(-1)
        maps[name] = m.reshape(valid.shape)
    vals = np.abs(np.concatenate([m[valid] for m in maps.values()])) if maps else np.zeros(1)
    lim = float(max(0.05, np.percentile(vals, 99)))
    cmap = matplotlib.colormaps["RdBu_r"].with_extremes(bad="#9e9e9e")
    fig, axes = _subplots(1, len(maps), 2.9 * len(maps) + 0.8, 3.0,
                          dict(left=0.06, right=0.9, bottom=0.17, top=0.83, wspace=0.25), squeeze=False)
    im = None
    for ax, (name, m) in zip(axes[0], maps.items(), strict=True):
        im = ax.imshow(m, origin="lower", extent=(0, 90, 0, 90), cmap=cmap, vmin=-lim, vmax=lim, aspect="equal",
                       interpolation="nearest")
        ax.set_title(STYLES.get(name, {}).get("label", name), fontsize=9)
        ax.set_xlabel("θd (degrees)", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0][0].set_ylabel("θh (degrees)", fontsize=8)
    if fig.get_layout_engine() is None:
        fig.colorbar(im, cax=fig.add_axes([0.92, 0.17, 0.015, 0.66])).ax.tick_params(labelsize=7)
    else:
        fig.colorbar(im, ax=axes[0].tolist()).ax.tick_params(labelsize=7)
    fig.suptitle(f"{title}: ln(1 + y_model) − ln(1 + y_true) at φd = 90° (red: brighter; grey: below the "
                 f"surface)", fontsize=9.5)
    figures.save(fig, path)
    return lim


def _environment() -> jinja2.Environment:
    """The fit's templates, then the report's (its style sheet), in the harness's environment."""
    env = html.environment(TEMPLATES, REPORT_TEMPLATES)
    env.filters.update(rgb=lambda v: " ".join(numbers.number(x, 3) for x in v))
    return env


def write_fit_page(root: Path, doc: dict) -> Path:
    """ROOT/fit.html from the fit.json document (figures already written)."""
    return write_text(Path(root) / "fit.html", _environment().get_template("fit.html").render(doc=doc))


def atlas_figure(path: Path, rows: list[dict], measure: str, ylabel: str, families: list[str],
                 titles: dict | None = None) -> None:
    """One panel per family: ``measure`` (a key of each row's "phong" / "blinn-phong" "mapped" / "fitted")
    against roughness, log-log."""
    fig, axes = _subplots(1, len(families), 3.2 * len(families), 3.1,
                          dict(left=0.8 / (3.2 * len(families)), right=0.99, bottom=0.27, top=0.9, wspace=0.08),
                          squeeze=False, sharey=True)
    for ax, family in zip(axes[0], families, strict=True):
        rs = sorted((r for r in rows if r["family"] == family), key=lambda r: r["roughness"])
        x = [r["roughness"] for r in rs]
        for lobe in ("phong", "blinn-phong"):
            for which in ("mapped", "fitted"):
                y = [r[lobe][which].get(measure) for r in rs]
                if any(v is not None for v in y):
                    st = STYLES[f"{lobe} {which}"]
                    ax.plot(x, [v if v is not None and v > 0 else np.nan for v in y], marker="o", ms=3,
                            **{k: v for k, v in st.items()})
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title((titles or {}).get(family, family), fontsize=9)
        ax.set_xlabel("roughness a", fontsize=8)
        ax.grid(alpha=0.3, which="both")
        ax.tick_params(labelsize=7)
    axes[0][0].set_ylabel(ylabel, fontsize=8)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=7.5, frameon=False)
    figures.save(fig, path)


def write_atlas_page(root: Path, doc: dict) -> Path:
    """ROOT/index.html from the atlas.json document (figures already written)."""
    return write_text(Path(root) / "index.html", _environment().get_template("atlas.html").render(doc=doc))


def contact_sheet(path: Path, images: dict, families: list[str], roughness: list[float], titles: dict) -> None:
    """The atlas's spheres: per family a row each of the truth and the four parameter sets, one column
    per roughness; one exposure per family (its truths' 99th-percentile luminance shown as white)."""
    names = ["truth", "phong mapped", "phong fitted", "blinn-phong mapped", "blinn-phong fitted"]
    rows = [(f, n) for f in families for n in names]
    width = 0.95 * len(roughness) + 1.9
    fig, axes = _subplots(len(rows), len(roughness), width, 0.95 * len(rows),
                          dict(left=1.9 / width, right=0.99, bottom=0.02, top=0.97, wspace=0.04, hspace=0.04),
                          squeeze=False)
    for f in families:
        truths = np.concatenate([images[(f, a)]["truth"].reshape(-1, 3) for a in roughness if (f, a) in images])
        y = truths @ Y_WEIGHTS
        y99 = float(np.percentile(y[y > 0], 99)) if np.any(y > 0) else 1.0
        ev = -math.log2(y99) if y99 > 0 else 0.0
        for i, n in enumerate(names):
            for j, a in enumerate(roughness):
                ax = axes[rows.index((f, n))][j]
                ax.set_xticks([])
                ax.set_yticks([])
                if (f, a) in images:
                    ax.imshow(srgb(images[(f, a)][n], ev), interpolation="nearest")
                if rows.index((f, n)) == 0:
                    ax.set_title(f"a = {a:g}", fontsize=8)
                if j == 0:
                    label = STYLES.get(n, {}).get("label", n) if n != "truth" else "Mitsuba (truth)"
                    ax.set_ylabel((f"{titles.get(f, f)}\n" if i == 0 else "") + label, fontsize=7, rotation=0,
                                  ha="right", va="center")
    figures.save(fig, path)
