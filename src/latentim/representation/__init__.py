"""State, action and effect representations (Sections 6.1, 6.3): depth autoencoder, scaling, VAE.

``latentim.fit.stage`` (fit everything, save, load) is imported on demand.
"""

from latentim.representation.autoencoder import DepthAutoencoder, StateEncoder
from latentim.representation.scaling import MinMaxScaling, SAEScaling
from latentim.representation.vae import LatentEncoder, LatentVAE, vae_loss

__all__ = [
    "DepthAutoencoder",
    "LatentEncoder",
    "LatentVAE",
    "MinMaxScaling",
    "SAEScaling",
    "StateEncoder",
    "vae_loss",
]
