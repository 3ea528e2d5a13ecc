"""The fit stage (Chapter 6): a data set -> depth encoder, VAE, regions and their figures."""
