"""The run history's tables (SQLAlchemy Core): one row per run, and below it its scenes, their
renders, each render's timing samples, the ladder's rungs and the agreement checks.

| table          | one row per                     | holds                                                        |
|----------------|---------------------------------|--------------------------------------------------------------|
| runs           | ``phong-validate run --history`` | commit, branch, dirty, time, machine key, settings, versions |
| scenes         | scene of a run                  | verdict, size, spp, supersample, the scene file's SHA-256     |
| renders        | image of a scene's ladder       | seconds, cached, the image's and its standard error's digests |
| timing_samples | warm frame and pass of a render | seconds (every sample, not a median)                          |
| rungs          | step of a scene's ladder        | its verdict, every metric (JSON), the noise-free error        |
| checks         | agreement test of a scene       | must pass, verdict, the test's numbers (JSON)                 |
| accepted       | ``phong-validate accept``        | scene, measure (None: all), the run, note, who, when          |
| pairs          | ``compare A B --remeasure``      | both refs and commits, machine key, settings, every finding   |

A run whose ``failure`` is set (``phong-validate history``: the commit did not install, or its run
crashed) has no scenes: a gap in the series, never a baseline.

Images live beside the database in a content-addressed store (validation.history.images); rows
name them by digest. The tables are created and upgraded by the Alembic migrations shipped in
validation/history/migrations (never by ``metadata.create_all``), so a database made by an older
version is brought up to date when it is opened.
"""
from __future__ import annotations

import sqlalchemy as sa

__all__ = ["metadata", "runs", "scenes", "renders", "timing_samples", "rungs", "checks", "accepted", "pairs"]

metadata = sa.MetaData(naming_convention={
    "ix": "ix_%(table_name)s_%(column_0_N_name)s", "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s", "pk": "pk_%(table_name)s"})

DIGEST = sa.String(64)


def _parent(table: str) -> sa.Column:
    return sa.Column(f"{table[:-1]}_id", sa.Integer, sa.ForeignKey(f"{table}.id", ondelete="CASCADE"),
                     nullable=False, index=True)


runs = sa.Table(
    "runs", metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("created", sa.String(40), nullable=False),        # ISO 8601, UTC (the run's metrics.json)
    sa.Column("recorded", sa.String(40), nullable=False),       # when it was written here
    sa.Column("commit_sha", sa.String(64), index=True),
    sa.Column("branch", sa.String(255), index=True),
    sa.Column("dirty", sa.Boolean),
    sa.Column("machine_key", sa.String(32), nullable=False, index=True),
    sa.Column("machine", sa.JSON, nullable=False),
    sa.Column("versions", sa.JSON, nullable=False),
    sa.Column("settings", sa.JSON, nullable=False),
    sa.Column("command", sa.JSON, nullable=False),
    sa.Column("report", sa.Text),                               # the report's folder, as given
    sa.Column("exit_status", sa.Integer, nullable=False),
    sa.Column("seconds", sa.Float),
    sa.Column("failure", sa.Text),                              # why the commit's run failed: a gap (backfill)
)

scenes = sa.Table(
    "scenes", metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    _parent("runs"),
    sa.Column("name", sa.String(255), nullable=False),
    sa.Column("file", sa.Text),
    sa.Column("source_digest", DIGEST),
    sa.Column("verdict", sa.String(16), nullable=False),
    sa.Column("width", sa.Integer, nullable=False),
    sa.Column("height", sa.Integer, nullable=False),
    sa.Column("spp", sa.Integer, nullable=False),
    sa.Column("supersample", sa.Integer, nullable=False),
    sa.Column("seconds", sa.Float),
    sa.UniqueConstraint("run_id", "name"),
)

renders = sa.Table(
    "renders", metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    _parent("scenes"),
    sa.Column("render", sa.String(64), nullable=False),         # the ladder's render id: truth, native_phong, ...
    sa.Column("side", sa.String(16), nullable=False),           # mitsuba | native
    sa.Column("label", sa.Text, nullable=False),
    sa.Column("seconds", sa.Float),                             # native: the median warm frame
    sa.Column("cached", sa.Boolean),                            # Mitsuba: seconds are the original render's
    sa.Column("same_as", sa.String(64)),
    sa.Column("image_digest", DIGEST),
    sa.Column("stderr_digest", DIGEST),
    sa.Column("shading", sa.String(16)),
    sa.Column("model", sa.String(16)),
    sa.Column("supersample", sa.Integer),
    sa.Column("meta", sa.JSON, nullable=False),
    sa.UniqueConstraint("scene_id", "render"),
)

timing_samples = sa.Table(
    "timing_samples", metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    _parent("renders"),
    sa.Column("pass", sa.String(32), nullable=False),           # vertex, setup, fragments, shade, ..., total
    sa.Column("i", sa.Integer, nullable=False),                 # the warm frame's index
    sa.Column("seconds", sa.Float, nullable=False),
    sa.Index("ix_timing_samples_render_id_i", "render_id", "i"),     # the order every reader takes them in
)

rungs = sa.Table(
    "rungs", metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    _parent("scenes"),
    sa.Column("rung", sa.String(64), nullable=False),
    sa.Column("step", sa.String(16), nullable=False),
    sa.Column("render", sa.String(64), nullable=False),
    sa.Column("base", sa.String(64)),
    sa.Column("expected", sa.String(16), nullable=False),
    sa.Column("verdict", sa.String(16)),                        # its noise test's, where it has one
    sa.Column("against", sa.String(16), nullable=False),        # truth | base: what ``metrics`` measured
    sa.Column("rel_mse", sa.Float),
    sa.Column("noise_free_mse", sa.Float),
    sa.Column("noise_free_mse_stderr", sa.Float),
    sa.Column("noise_free_rel_mse", sa.Float),
    sa.Column("noise_free_rel_mse_stderr", sa.Float),
    sa.Column("scale", sa.Float),                               # step 7: the exposure scale measured with
    sa.Column("metrics", sa.JSON),                              # metrics.compare's whole summary
    sa.Column("vs_base", sa.JSON),
    sa.UniqueConstraint("scene_id", "rung"),
)

checks = sa.Table(
    "checks", metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    _parent("scenes"),
    sa.Column("name", sa.String(32), nullable=False),           # brdf | agreement | ambient
    sa.Column("must_pass", sa.Boolean, nullable=False),
    sa.Column("verdict", sa.String(16), nullable=False),
    sa.Column("agreement", sa.JSON, nullable=False),
    sa.UniqueConstraint("scene_id", "name"),
)

accepted = sa.Table(
    "accepted", metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    _parent("runs"),
    sa.Column("scene", sa.String(255), nullable=False, index=True),
    sa.Column("measure", sa.String(255)),                       # a measure or family (timing/...); None: all
    sa.Column("note", sa.Text, nullable=False),
    sa.Column("who", sa.String(255), nullable=False),
    sa.Column("email", sa.String(255)),
    sa.Column("created", sa.String(40), nullable=False),        # ISO 8601, UTC
)

pairs = sa.Table(
    "pairs", metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("created", sa.String(40), nullable=False),        # ISO 8601, UTC
    sa.Column("base_ref", sa.String(255), nullable=False),
    sa.Column("base_commit", sa.String(64)),
    sa.Column("new_ref", sa.String(255), nullable=False),
    sa.Column("new_commit", sa.String(64)),
    sa.Column("machine_key", sa.String(64), nullable=False),
    sa.Column("exit_status", sa.Integer, nullable=False),
    sa.Column("settings", sa.JSON, nullable=False),
    sa.Column("findings", sa.JSON, nullable=False),             # every finding, as compare --json writes it
)
