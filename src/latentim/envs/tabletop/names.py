"""What the table-top world names (Sections 7.1-7.2): objects, apertures, flags, and the
layout of its action and effect vectors. Every stage that stores or reads them imports
these from here.

The object and aperture names are the config's (``tabletop.objects`` and
``tabletop.apertures`` are validated against them, and the config is the lower layer).
"""

from __future__ import annotations

from latentim.config.tabletop import APERTURES, OBJECTS

OBJECT_NAMES: tuple[str, ...] = OBJECTS
APERTURE_NAMES: tuple[str, ...] = APERTURES

# Bit flags of an interaction; 0 means a clean interaction.
FLAG_IK_FAILED = 1
FLAG_LEFT_TABLE = 2
FLAG_UNSTABLE = 4

ACTION_DIM = 5  # (r_path, phi_path, one-hot closed / half-open / open), Section 7.1.2
EFFECT_DIM = 5  # (dx, dy, dz, sin dphi_z, cos dphi_z), Section 7.1.3
EFFECT_NAMES: tuple[str, ...] = ("dx", "dy", "dz", "sin_dphi_z", "cos_dphi_z")
