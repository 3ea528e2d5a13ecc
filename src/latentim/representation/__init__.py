"""State, action and effect representations (Sections 6.1, 6.3): depth autoencoder, scaling, VAE.

The fit stage (:mod:`latentim.fit`) trains them on a data set, saves and loads them.
"""

from latentim.representation.autoencoder import DepthAutoencoder, StateEncoder
from latentim.representation.scaling import MinMaxScaling, SAEScaling
from latentim.representation.vae import LatentVAE, vae_loss

__all__ = [
    "DepthAutoencoder",
    "LatentVAE",
    "MinMaxScaling",
    "SAEScaling",
    "StateEncoder",
    "vae_loss",
]
