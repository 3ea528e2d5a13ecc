"""Teachers that form their regions online over (S, A) while they explore (docs/teachers.md).

* :mod:`.regions`: the online loop (one forward model per region, regions cut in two as
  they fill), with R-IAC's split (Baranes & Oudeyer 2009) or Chapter 5's V-IAC / PE-IAC
  rules (:mod:`latentim.iac.splitting`);
* :mod:`.alp_gmm`: ALP-GMM's regions (Portelas et al. 2019), a GMM refitted on (S, A, ALP).

A layer of its own above :mod:`latentim.exploration` and :mod:`latentim.iac`, whose parts
it combines (the thesis's forward models and streams, Chapter 5's splits); none of the
thesis's stages imports it.
"""

from latentim.online import grid as _grid  # registers the online teachers for the grids

__all__: list[str] = []
del _grid
