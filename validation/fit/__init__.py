"""The best Phong a BSDF allows: fits of the Phong and Blinn-Phong lobes to Mitsuba's own BSDFs,
and the materials atlas.

    directions.py      the direction set: pairs (b, s) over both hemispheres, with their weights
    objective.py       the Phong and Blinn-Phong models in numpy, and the weighted error (the metric)
    fit.py             the fit (scipy's least squares from several starts), cached in $PHONG_CACHE/fits
    table.py           the fitted-parameters table phong reads (phong.materials.FittedTable)
    scene.py           a scene's materials as their fits (the ladder's step 2a, phong_parameters = "fitted")
    document.py        fit.json of ``phong-validate fit``, and its outputs
    console.py         the table of the fits and the warnings ``phong-validate fit`` prints
    atlas_settings.py  what the atlas sweeps: families, roughness grid, thresholds (no Mitsuba loaded)
    atlas.py           the materials atlas: errors against roughness for plastics and conductors
    page.py            fit.html and the atlas page, with their matplotlib figures (templates/)
"""
