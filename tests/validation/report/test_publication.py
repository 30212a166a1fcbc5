"""Publication outputs: every figure as PNG, PDF and SVG (validation/publish/figures.save, the styles of
validation/publish/style.py) and every table as CSV and booktabs LaTeX (validation/publish/tables.py).

The vector files are parsed: the PDF's header, trailer and fonts (TrueType, embedded: a FontFile2
for every font descriptor, no Type 3 bitmaps), the SVG as XML with its glyphs as paths. The LaTeX
compiles where pdflatex exists (else its booktabs rules and cells are checked).
"""
import csv
import io
import json
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET

import pytest
from PIL import Image

from validation.publish import figures, style, tables
from validation.publish.tables import Column, Table

SVG = "{http://www.w3.org/2000/svg}"


def _figure(path, name="screen"):
    with figures.style(name):
        fig, ax = figures.subplots(height=3.0)
        ax.plot([1, 2, 3], [1e-3, 2e-4, 5e-5], "o-", label="4 native phong")
        ax.set_yscale("log")
        ax.set_xlabel("object[0].subdivisions")
        ax.set_ylabel(r"relMSE ($\Delta$ vs truth)")
        ax.legend()
        return figures.save(fig, path)


def check_pdf(path):
    """A real PDF whose every font is TrueType and embedded."""
    data = path.read_bytes()
    assert data.startswith(b"%PDF-1.") and data.rstrip().endswith(b"%%EOF")
    assert re.search(rb"startxref\s+\d+", data)
    descriptors = re.findall(rb"<< /Type /FontDescriptor (.*?)>>", data, re.S)
    assert descriptors, "no fonts"
    assert all(b"/FontFile2" in d for d in descriptors), "a font is not embedded as TrueType"
    assert b"/Subtype /Type3" not in data, "Type 3 fonts (pdf.fonttype 3) are bitmaps in most viewers"
    assert re.search(rb"/BaseFont /[A-Z]{6}\+DejaVuSans", data)        # a subset, embedded


def check_svg(path):
    """Well-formed SVG, its text as glyph paths (no font needed to show it)."""
    root = ET.parse(path).getroot()
    assert root.tag == f"{SVG}svg" and root.get("width").endswith("pt") and root.get("viewBox")
    assert not list(root.iter(f"{SVG}text")), "svg.fonttype must be 'path'"
    glyphs = [p for p in root.iter(f"{SVG}path") if (p.get("id") or "").startswith("DejaVuSans-")]
    assert len(glyphs) >= 10
    return root


def test_save_writes_png_pdf_and_svg_beside_each_other(tmp_path):
    out = _figure(tmp_path / "fig.png")
    assert set(out) == {"png", "pdf", "svg"} and all(p.parent == tmp_path and p.stem == "fig" for p in out.values())
    check_pdf(out["pdf"])
    check_svg(out["svg"])
    with Image.open(out["png"]) as im:
        assert im.size == (round(7.2 * 110), round(3.0 * 110))
    # no dates in the files: the same figure gives the same bytes (content-addressed stores can dedupe)
    again = _figure(tmp_path / "again")
    for fmt in ("pdf", "svg", "png"):
        assert again[fmt].read_bytes() == out[fmt].read_bytes(), fmt


def test_paper_style_is_one_column(tmp_path):
    out = _figure(tmp_path / "paper.png", "paper")
    s = style.STYLES["paper"]
    with Image.open(out["png"]) as im:
        assert im.size[0] == round(3.5 * 300) and im.size[1] == round(3.0 * s.scale * 300)
    root = check_svg(out["svg"])
    assert float(root.get("width")[:-2]) == pytest.approx(3.5 * 72)
    check_pdf(out["pdf"])
    assert re.search(rb"/MediaBox \[ ?0 0 252 ", out["pdf"].read_bytes())     # 3.5 in = 252 pt
    assert style.current().name == "screen"                                    # the style ends with its block
    with pytest.raises(ValueError, match="expected one of screen, paper"):
        with style.use("poster"):
            pass


def test_the_report_writes_its_chart_and_tables_for_print(run_report):
    _, out, _ = run_report
    doc = json.loads((out / "metrics.json").read_text())
    s = next(x for x in doc["scenes"] if x["name"] == "tiny-shadow")
    folder = out / s["slug"]
    assert s["files"]["chart_formats"] == {"png": "ladder.png", "pdf": "ladder.pdf", "svg": "ladder.svg"}
    check_pdf(folder / "ladder.pdf")
    check_svg(folder / "ladder.svg")
    assert set(s["files"]["tables"]) == {"ladder", "regions", "effects"}
    assert doc["tables"] == {"scenes": {"csv": "scenes.csv", "tex": "scenes.tex"}}
    # CSV: full precision, the numbers of metrics.json exactly
    rows = list(csv.DictReader((folder / "ladder.csv").open()))
    by = {r["rung"]: r for r in rows}
    for rung in s["ladder"][1:]:
        assert float(by[rung["id"]]["rel_mse_vs_truth"]) == rung["vs_truth"]["rel_mse"]
    assert by["truth"]["rel_mse_vs_base"] == ""                       # missing: an empty field
    index = list(csv.DictReader((out / "scenes.csv").open()))
    assert [r["scene"] for r in index] == ["tiny-glossy", "tiny-shadow"]
    for name in ("ladder", "regions", "effects"):
        check_latex((folder / f"{name}.tex").read_text())
    check_latex((out / "scenes.tex").read_text())
    assert r"Time [$\mathrm{ms}$]" in (folder / "ladder.tex").read_text()


def check_latex(tex: str):
    """booktabs rules, one cell per column in every row, no unescaped specials; compiled if possible."""
    lines = tex.splitlines()
    spec = re.search(r"\\begin\{tabular\}\{([lr]+)\}", tex).group(1)
    assert [ln for ln in lines if ln in (r"\toprule", r"\midrule", r"\bottomrule")] == [
        r"\toprule", r"\midrule", r"\bottomrule"]
    assert r"\hline" not in tex and "|" not in spec
    body = lines[lines.index(r"\toprule") + 1:lines.index(r"\bottomrule")]
    for ln in (x for x in body if x != r"\midrule"):
        assert ln.endswith(r" \\") and len(re.split(r"(?<!\\)&", ln)) == len(spec), ln
        text = re.sub(r"\$[^$]*\$", "", ln)                             # outside math
        assert not re.search(r"(?<!\\)[_%#]", text), ln
    if shutil.which("pdflatex"):
        compile_latex(tex)


def compile_latex(tex: str):
    import tempfile
    from pathlib import Path
    doc = "\\documentclass{article}\\usepackage{booktabs}\\begin{document}\n" + tex + "\n\\end{document}\n"
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "t.tex").write_text(doc)
        r = subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error", "t.tex"], cwd=d,
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stdout[-2000:]


@pytest.mark.skipif(not shutil.which("pdflatex"), reason="no pdflatex here (make system-deps installs it: "
                    "apt-get install --no-install-recommends texlive-latex-base texlive-latex-recommended)")
def test_latex_tables_compile():
    t = Table([Column("rung", "Render", text=True), Column("rel_mse", "relMSE"), Column("t", "Time", "ms"),
               Column("f", "Within noise", "%", scale=100.0)],
              [{"rung": "4 native_phong & co", "rel_mse": 1.2e-5, "t": 12.5, "f": 0.9975}, {"rung": "x_y"}])
    compile_latex(tables.to_latex(t))


def test_tables_csv_and_latex():
    t = Table([Column("step", "Step", text=True), Column("rel_mse", "relMSE vs truth"),
               Column("time_ms", "Time", "ms"), Column("within", "Within noise", "%", digits=4, scale=100.0),
               Column("L", "Radiance", "W m^-2 sr^-1"), Column("note", text=True, latex=False)],
              [{"step": "4 native_phong", "rel_mse": 1.2345678e-5, "time_ms": 12.3456, "within": 0.99751,
                "L": 250000.0, "note": "a, b"},
               {"step": "50% & #1", "rel_mse": None, "time_ms": float("nan"), "within": 1.0, "L": 0.5}])
    rows = list(csv.reader(io.StringIO(tables.to_csv(t))))
    assert rows[0] == ["step", "rel_mse", "time_ms", "within", "L", "note"]
    assert float(rows[1][1]) == 1.2345678e-5 and rows[1][5] == "a, b"       # full precision; quoted
    assert rows[2][1] == "" and rows[2][2] == ""                            # None and NaN: empty
    tex = tables.to_latex(t)
    check_latex(tex)
    assert "note" not in tex and "a, b" not in tex                          # CSV-only column
    assert r"4 native\_phong & $1.23\times10^{-5}$ & 12.3 & 99.75 & $2.50\times10^{5}$ \\" in tex
    assert r"50\% \& \#1 & -- & -- & 100 & 0.5 \\" in tex
    assert r"Radiance [$\mathrm{W}\,\mathrm{m}^{-2}\,\mathrm{sr}^{-1}$]" in tex and r"Within noise [\%]" in tex
