"""The fit stage (Chapter 6): a data set -> depth encoder, VAE, regions and their figures.

* :mod:`latentim.fit.reading` -- open and check a data set, read its depth images, hash it;
* :mod:`latentim.fit.steps` -- the fitting steps (autoencoder, scaling, VAE, elbow, regions);
* :mod:`latentim.fit.stage` -- :func:`fit_all`, every step in order, into a models folder;
* :mod:`latentim.fit.artifacts` -- the models folder on disk: write, read, :func:`load_fitted`;
* :mod:`latentim.fit.vae_seeds` -- the VAE seed study;
* :mod:`latentim.fit.seeding` -- the named random streams;
* :mod:`latentim.fit.threads` -- the pinned thread count, the pool of independent fits;
* :mod:`latentim.fit.figures` -- the figures and tables of a fit.
"""

from latentim.fit.artifacts import FittedModels, load_fitted, read_manifest, read_regions
from latentim.fit.reading import read_interactions, validate_interactions
from latentim.fit.seeding import derive_seed, vae_streams, with_vae_seed
from latentim.fit.stage import fit_all
from latentim.fit.vae_seeds import adjusted_rand_matrix, read_seed_study, seed_study_markdown

__all__ = [
    "FittedModels",
    "adjusted_rand_matrix",
    "derive_seed",
    "fit_all",
    "load_fitted",
    "read_interactions",
    "read_manifest",
    "read_regions",
    "read_seed_study",
    "seed_study_markdown",
    "vae_streams",
    "validate_interactions",
    "with_vae_seed",
]
