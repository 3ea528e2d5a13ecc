"""latentim: intrinsically motivated exploration (IAC, PE-IAC and LatentIM)."""

__version__ = "0.2.0"
