"""The divergence ladder: from the physical truth to native flat shading, one change a step, each
measured against its base and against the truth.

    settings.py    how a ladder renders: spp, supersampling, seed, backend, which tests must pass
                   (no Mitsuba loaded, so the command line can show the defaults)
    divergence.py  the ladder: its references and native renders, its rungs, their agreement checks
    costs.py       what each effect a scene calls for costs in time, and dropping it in accuracy
    external.py    other renderers' images (``--image``, ``--renderer``) measured on the ladder

The measures themselves (metrics, the exposure scale, signed maps, the agreement test) are
validation.measure's.
"""
