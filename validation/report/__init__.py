"""The report of ``phong-validate run``, made from its scenes' ladders and read back from metrics.json:

    scene.py          one scene's report: its ladder, stability table, files and metrics.json entry
    document.py       metrics.json: a scene's entry, the whole document (metrics.schema.json beside it)
    outcome.py        the run's exit status and its document, from its scenes' entries
    files.py          a scene's files: every render as EXR with a PNG preview, the maps, the ladder chart
    figures.py        the pictures: previews, false-colour maps with colour bars, the ladder chart
    pages.py          the HTML pages (Jinja2, templates/), opened from disk with no server
    report_tables.py  the report's tables as CSV and LaTeX (validation.publish.tables)
    console.py        the summary table on the console

The figures are saved as PNG, PDF and SVG in the figure style in use (validation.publish).
"""
