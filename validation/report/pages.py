"""The report's HTML pages, made from the metrics.json document alone: Jinja2 templates in
validation/report/templates/, CSS and scripts inline, so they open from disk with no server and no
network.

    OUTDIR/index.html            one row per scene; sortable; a filter for failures; a name search
    OUTDIR/<scene>/index.html    the scene's page

and, from the same document, the tables of validation.report.report_tables (CSV and LaTeX).
"""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import jinja2
from markupsafe import Markup

from validation.measure.regions import REGION_TEXT
from validation.phases import Phases, summed
from validation.publish import html
from validation.report import figures, report_tables, spectra
from validation.store import write_json, write_text

__all__ = ["write_report", "environment", "TEMPLATES"]

TEMPLATES = Path(__file__).parent / "templates"


def environment(*first: Path) -> jinja2.Environment:
    """A new environment of the report's templates (validation.publish.html), with the report's
    filters and globals; the templates of ``first`` (another page's folders) are looked up before
    the report's, so that those pages can include the report's style sheet and macros."""
    env = html.environment(*first, TEMPLATES)
    env.filters.update(tojson_compact=lambda x: json.dumps(x, sort_keys=True))
    env.globals.update(gradient=figures.css_gradient, REGION_TEXT=REGION_TEXT)
    return env


def _stability_html(env, entry: dict):
    """The stability section's body in its own layout (templates/stability.html), or None (the page
    then shows the entry as it is) when there is no such template or it fails."""
    if "stability" not in entry or not (TEMPLATES / "stability.html").is_file():
        return None
    try:
        return Markup(env.get_template("stability.html").render(stability=entry["stability"], s=entry))
    except Exception as e:  # noqa: BLE001 - another tool's template must not sink the report
        warnings.warn(f"{entry['name']}: templates/stability.html failed ({type(e).__name__}: {e}); "
                      f"the stability entry is shown as it is", RuntimeWarning, stacklevel=2)
        return None


def write_report(doc: dict, root: Path, phases: Phases | None = None) -> None:
    """index.html, the scene pages, the tables and metrics.json into ``root`` (a staging folder);
    the tables' file names go into the document (``files.tables`` of a scene, ``tables`` at the top),
    and so do the run's ``phases`` (validation.phases): the scenes' summed, then ``phases``, the
    run's own, with the time of everything but metrics.json as its "pages"."""
    phases = phases or Phases()
    with phases.timed("pages"):
        _write_pages(doc, root)
    doc["phases"] = summed(*(e.get("phases") for e in doc["scenes"]), phases.as_dict())
    write_json(root / "metrics.json", doc)


def _write_pages(doc: dict, root: Path) -> None:
    env = environment()
    for entry in doc["scenes"]:
        entry.setdefault("files", {})["tables"] = report_tables.write_scene_tables(entry, root / entry["slug"])
    doc["tables"] = {"scenes": report_tables.write_index_table(doc, root)}
    section = spectra.section(doc, root)
    if section is not None:
        doc["spectra"] = section
    for entry in doc["scenes"]:
        page = env.get_template("scene.html").render(doc=doc, s=entry, stability_html=_stability_html(env, entry))
        write_text(root / entry["slug"] / "index.html", page)
    write_text(root / "index.html", env.get_template("index.html").render(doc=doc))
