"""Publication outputs: figures in the style asked for (style.py) written as PNG, PDF and SVG
(figures.py), tables written as CSV and booktabs LaTeX (tables.py), numbers as the pages show them
(numbers.py), and HTML pages: the one Jinja environment and JSON safe inside a <script> (html.py).
Every part of the harness that draws, tabulates or writes a page (the report, sweeps, studies,
fits, the atlas, the dashboard) goes through here."""
