"""validation: the harness that checks the native Phong renderer against Mitsuba 3.

    from validation.reference import render_reference      # Mitsuba reference, mean + stderr, cached
    from validation.consistency import agreement_of        # per-pixel z-test, native vs reference
    from validation import mitsuba_scene                   # phong.Scene -> Mitsuba scene
    from validation import phong_bsdf                      # the `phong` BSDF plugin for Mitsuba
    from validation import metrics                         # image-difference metrics (no Mitsuba)

Submodules are not imported here: importing ``validation`` does not load Mitsuba.
The console script ``phong-validate`` is validation.cli:main.
"""
__version__ = "0.1.0"
