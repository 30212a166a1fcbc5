"""How a divergence ladder is rendered (validation.ladder.divergence); this module loads no Mitsuba,
so the command line can name its choices and defaults."""
from __future__ import annotations

from dataclasses import dataclass

from phong.scene import AUTO_SPP, Scene
from validation.fit.directions import DEFAULT_SAMPLES as DEFAULT_FIT_SAMPLES
from validation.fit.objective import DEFAULT_METRIC as DEFAULT_FIT_METRIC

__all__ = ["LadderSettings", "DEFAULT_SUPERSAMPLE", "MUST_PASS_MODES"]

#: k of the native k x k box filter unless asked otherwise: at 1024 spp, k = 4 leaves pixels whose
#: quadrature error exceeds the Monte Carlo noise (z up to ~7.7 on the suite's spheres); k = 8 does not.
DEFAULT_SUPERSAMPLE = 8
MUST_PASS_MODES = ("auto", "all", "none")


@dataclass(frozen=True)
class LadderSettings:
    """How a ladder is rendered; None means "the scene's own" (spp) or the default (supersample); spp
    "auto": each reference renders until it is precise enough (validation.mitsuba.auto_spp)."""
    spp: int | str | None = None
    supersample: int | None = None
    seed: int = 0
    backend: str = "llvm"
    cache: bool = True
    must_pass: str = "auto"
    timing_runs: int = 3
    fit_metric: str = DEFAULT_FIT_METRIC        # step 2a's fits (validation.fit)
    fit_samples: int = DEFAULT_FIT_SAMPLES

    def spp_for(self, scene: Scene) -> int | str:
        """The references' spp: a number, or "auto"."""
        spp = self.spp if self.spp is not None else scene.reference.spp
        return spp if spp == AUTO_SPP else int(spp)

    def k_for(self, scene: Scene) -> int:
        return int(self.supersample if self.supersample is not None
                   else max(DEFAULT_SUPERSAMPLE, scene.render.supersample))
