"""Exploration regions (Section 6.4, 8): region formers, GMM, elbow, characterisation."""

from latentim.regions.base import RegionFormer, RegionSpaces
from latentim.regions.characterise import RegionProfile, characterise_regions
from latentim.regions.elbow import chord_distances, find_elbow
from latentim.regions.formers import (
    REGION_FORMERS,
    FormerContext,
    GMMFormer,
    LatentEncoding,
    LatentGMMFormer,
    RandomFormer,
    SpaceGMMFormer,
    make_former,
    register_former,
)
from latentim.regions.gmm import GMMParams, fit_gmm

__all__ = [
    "REGION_FORMERS",
    "FormerContext",
    "GMMFormer",
    "GMMParams",
    "LatentEncoding",
    "LatentGMMFormer",
    "RandomFormer",
    "RegionFormer",
    "RegionProfile",
    "RegionSpaces",
    "SpaceGMMFormer",
    "characterise_regions",
    "chord_distances",
    "find_elbow",
    "fit_gmm",
    "make_former",
    "register_former",
]
