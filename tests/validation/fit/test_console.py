"""validation/fit/console.py: the table and the warnings ``phong-validate fit`` prints."""
from rich.console import Console

from validation.fit import console


def _fit(material, converged=True, blinn_converged=True):
    return {"scene": "s", "material": material, "bsdf": "roughplastic", "converged": converged, "message": "max nfev",
            "mapped": {"error": 0.123456, "alpha": 41.0}, "fitted": {"error": 0.05, "alpha": 37.25},
            "blinn-phong": {"converged": blinn_converged, "message": "ftol", "mapped": {"error": 0.2, "alpha": 160.0},
                            "fitted": {"error": 0.04, "alpha": 150.0}}}


DOC = {"metric": "log", "samples": 4096, "fits": [_fit("red"), _fit("blue", blinn_converged=False)]}


def test_the_table_has_a_row_a_material_to_four_digits():
    out = Console(width=200, record=True, markup=False, highlight=False)
    out.print(console.summary_table(DOC))
    text = out.export_text()
    assert "phong-validate fit: 2 materials, metric log, 4096 direction pairs" in text
    rows = {cells[1]: cells for line in text.splitlines()
            if len(cells := [c.strip() for c in line.split("│")[1:-1]]) == 10}
    assert rows["red"] == ["s", "red", "roughplastic", "0.1235", "0.05", "41", "37.25", "0.2", "0.04", "yes"]
    assert rows["blue"][-1] == "NO"


def test_a_fit_that_did_not_converge_is_warned_about_with_its_reason():
    assert console.not_converged(DOC) == [
        "phong-validate: warning: blue: a fit stopped before converging (ftol); its error is reported"]
