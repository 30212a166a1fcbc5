"""The run history: runs recorded into a database, compared two at a time, and followed as
series on the regression dashboard.

    database.py      open a history (an SQLite path or an SQLAlchemy URL): WAL, busy timeout, migrations
    schema.py        the tables (SQLAlchemy Core); migrations/ the Alembic environment and versions
    images.py        the content-addressed image store beside the database
    record.py        a run's rows from its metrics.json and images; record one, load one back
    refs.py          BASE / NEW of ``phong-validate compare``: a report folder, a run id, a git ref
    settings.py      compare's thresholds and the backfill's choices (nothing heavy loaded)
    compare.py       two runs: digests, the noise-free error, the references' z-test, Mann-Whitney U
    reporters.py     a comparison as JUnit XML, Markdown and JSON
    commits.py       the commit graph (git) that orders a history
    series.py        a history as series: one measure of one scene on one machine and branch
    changepoints.py  where a series steps, and by how much
    accept.py        triage: a change marked as intended
    dashboard.py     the static dashboard site and dashboard.json (templates/)
    backfill.py      ``phong-validate history A..B``: each commit's own code run and recorded
"""
