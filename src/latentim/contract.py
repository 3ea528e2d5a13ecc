"""What latentim writes to disk, named once: the writer and every reader import it from here.

Three folders pass the data down the stages (Chapter 6's data flow):

* the **data set** (``latentim collect``, a Zarr store): one row per interaction, the
  columns of :data:`INTERACTION_FIELDS`;
* the **models folder** (``latentim fit``): :data:`MANIFEST_FILE` describes it, and
  :data:`INPUTS_FILE` holds what exploration reads, its label arrays named by
  :func:`labels_key`;
* the **experiment folder** (``latentim explore``): :data:`EXPERIMENT_FILE` and the
  Parquet tables whose columns are :data:`RUN_COLUMNS`, :data:`STEP_COLUMNS`,
  :data:`PROBE_COLUMNS` and :data:`REGION_COLUMNS`; a reader requires only the
  ``*_REQUIRED`` subsets and keeps any other column.

>>> labels_key("latent", 5)
'labels_latent_k5'
>>> former_state_prefix("latent", 5), former_seed_name("latent", 5)
('latent_k5_', 'regions.latent.k5')
>>> BUILTIN_METHODS
('latent', 'effect', 'state', 'action', 'random')
"""

from __future__ import annotations

# ----------------------------------------------------------------------------- data set

# The data set's schema: its store's root attribute ``schema``, and part of its content hash.
DATASET_SCHEMA = "latentim.tabletop.v1"

# One row per robot interaction (Section 7.2), in the order the store and the .npz hold them.
INTERACTION_FIELDS: tuple[str, ...] = (
    "depth",
    "object_type",
    "object_params",
    "action",
    "effect",
    "flags",
    "index",
)

# ----------------------------------------------------------------------------- models folder

MANIFEST_FILE = "manifest.json"
INPUTS_FILE = "exploration_inputs.npz"
REGIONS_FILE = "regions.parquet"
STATE_CODES_FILE = "state_codes.npz"
AUTOENCODER_FILE = "autoencoder.pt"
VAE_FILE = "vae.pt"
SCALING_FILE = "scaling.npz"
# Every region former's fitted state (its attributes ending in "_"), as arrays named
# "<method>_k<K>_<attribute without its _>"; the GMMs' arrays gave the file its name.
GMMS_FILE = "gmms.npz"
CONFIG_FILE = "config.yaml"
ELBOW_FILE = "elbow.csv"
FIGURES_DIR = "figures"
VAE_SEEDS_FILE = "vae_seeds.json"
VAE_SEEDS_SUMMARY = "vae_seeds.md"
VAE_SEEDS_DIR = "vae_seeds"
# The (S, A) routing of every label array (issue 22): arrays ``routed_<method>_k<K>`` [N],
# each point's region as an out-of-fold classifier on (S, A) predicts it, and one row per
# label array of how well it did.
ROUTING_FILE = "routing.npz"
ROUTING_TABLE = "routing.csv"
ROUTING_COLUMNS: tuple[str, ...] = (
    "key",
    "method",
    "n_regions",
    "classifier",
    "splitter",
    "folds",
    "neighbours",
    "accuracy",
)
# The data set's (S, A) predictability bound (latentim.data.predictability), as fit writes it.
PREDICTABILITY_FILE = "predictability.csv"

# The region formers that come with latentim (Section 8): LatentIM and its four baselines.
# A user's own former, registered with ``register_former``, is named like these.
BUILTIN_METHODS: tuple[str, ...] = ("latent", "effect", "state", "action", "random")
# EffectIM's effect-space variants (docs/preregistration.md §4), analysis formers that come
# with latentim too: the same GMM on the effect's position (dx, dy, dz) or its rotation
# (sin, cos of dphi_z) alone. Fitted only when ``representation.regions.effect_space_variants``
# asks; Fig. 8.2's EffectIM stays ``effect``, the full effect.
EFFECT_POSITION = "effect_position"
EFFECT_ROTATION = "effect_rotation"
EFFECT_SPACE_VARIANTS: tuple[str, ...] = (EFFECT_POSITION, EFFECT_ROTATION)
# Every region former that comes with latentim, in the order the report lists them.
SHIPPED_METHODS: tuple[str, ...] = (*BUILTIN_METHODS, *EFFECT_SPACE_VARIANTS)


def region_key(method: str, n_regions: int) -> str:
    """The one spelling of a region former at k regions, ``latent_k5``: every file name of
    its arrays starts from it."""
    return f"{method}_k{n_regions}"


def labels_key(method: str, n_regions: int) -> str:
    """Name of a label array in :data:`INPUTS_FILE`: the regions of ``method`` at k regions."""
    return f"labels_{region_key(method, n_regions)}"


def routed_key(method: str, n_regions: int) -> str:
    """Name of a routed label array in :data:`ROUTING_FILE`: ``routed_latent_k5``."""
    return f"routed_{region_key(method, n_regions)}"


def former_state_prefix(method: str, n_regions: int) -> str:
    """The start of the names, in :data:`GMMS_FILE`, of one former's fitted state arrays."""
    return f"{region_key(method, n_regions)}_"


def former_seed_name(method: str, n_regions: int, stream: str = "regions") -> str:
    """The name a former's (or the elbow scan's, ``stream="elbow"``) random stream is
    derived from, ``regions.latent.k5``: changing it changes every label."""
    return f"{stream}.{method}.k{n_regions}"


# What each region holds (Section 8.1), one row per (method, k, region).
REGION_COLUMNS: tuple[str, ...] = (
    "method",
    "n_regions",
    "region",
    "n_points",
    "label",
    "share_closed",
    "share_half_open",
    "share_open",
    "share_cup",
    "share_cylinder",
    "share_sphere",
    "share_lifted",
    "dphi_std_deg",
)
# What a reader of the experiment folder needs of it: the rest describes each region.
REGION_COLUMNS_REQUIRED: tuple[str, ...] = REGION_COLUMNS[:5]

# ----------------------------------------------------------------------------- experiment folder

# The thesis's four experiment grids (Chapter 8), in the order the report shows them, and
# the name of a grid the user builds on the command line.
FIG8_2 = "fig8_2"  # Fig. 8.2-8.4, Sections 8.2-8.3: the five region formers
TABLE8_1 = "table8_1"  # Table 8.1, Fig. 8.5: epsilon
TABLE8_2 = "table8_2"  # Table 8.2: the number of regions
STRATEGIES = "strategies"  # Section 8.4.3: IME, FC, SGS
THESIS_GRIDS: tuple[str, ...] = (FIG8_2, TABLE8_1, TABLE8_2, STRATEGIES)
# An analysis grid, none of the thesis's (docs/preregistration.md §4): EffectIM on the full
# effect, on its position and on its rotation, IME, N = 20 each, 400 steps.
EFFECT_SPACES = "effect_spaces"
EFFECT_SPACES_METHODS: tuple[str, ...] = ("effect", *EFFECT_SPACE_VARIANTS)
EFFECT_SPACES_RUNS = 20
# An analysis grid, none of the thesis's (issue 20, docs/teachers.md): the thesis's
# strategies beside teachers from the curriculum-learning literature, on LatentIM's regions.
TEACHERS_GRID = "teachers"
# The teachers that form their regions online over (S, A) (latentim.online.grid): runs of
# their own loop, not of the lockstep engine, recorded over LatentIM's regions.
ONLINE_TEACHERS: tuple[str, ...] = ("riac", "viac", "peiac", "alp_gmm")
TEACHERS_STRATEGIES: tuple[str, ...] = (
    "ime",
    "fc",
    "sgs",
    "exp3",
    "exp3s",
    "alp_greedy",
    "alp_prop",
    *ONLINE_TEACHERS,
)
TEACHERS_RUNS = 20
# The named grids that are none of the thesis's, in the order the report shows them.
ANALYSIS_GRIDS: tuple[str, ...] = (EFFECT_SPACES, TEACHERS_GRID)
CUSTOM_GRID = "custom"
# Runs per condition in the thesis (Section 8.2: N = 40; Tables 8.1, 8.2: N = 30; Section
# 8.4.3 does not say, and the default config takes 30 there).
THESIS_RUNS: dict[str, int] = {FIG8_2: 40, TABLE8_1: 30, TABLE8_2: 30}

EXPERIMENT_FILE = "experiment.yaml"
RUNS_FILE = "runs.parquet"
STEPS_FILE = "steps.parquet"
PROBES_FILE = "probes.parquet"
SHARDS_DIR = "shards"

# Errors of a region's forward model over every point of its region (Sections 8.2, 8.4.3).
PROBE_METRICS: tuple[str, ...] = ("mse", "mae_dx_cm", "mae_dy_cm", "mae_dz_cm", "mae_dphi_deg")

RUN_COLUMNS: tuple[str, ...] = (
    "run_id",
    "grid",
    "method",
    "strategy",
    "epsilon",
    "n_regions",
    "seed",
    "sgs_region",
    "theta",
    "K",
    "kappa",
    "steps",
)
STEP_COLUMNS: tuple[str, ...] = (
    "run_id",
    "step",
    "phase",
    "region",
    "chosen",
    "error",
    "lp",
    "n_train",
)
PROBE_COLUMNS: tuple[str, ...] = ("run_id", "step", "region", "n_points", *PROBE_METRICS)

# Beside the thesis's probe (issue 22, docs/exploration.md "Probes that do not read the
# answer"): its scaled MSE per channel, the same over the points the FM has not trained on,
# the (S, A)-routed probe, and the region-mean floor. One row per (run, probe step, region).
PROBE_DECOMPOSITION_FILE = "probe_decomposition.parquet"
EFFECT_CHANNELS: tuple[str, ...] = ("dx", "dy", "dz", "sin", "cos")
PROBE_DECOMPOSITION_COLUMNS: tuple[str, ...] = (
    "run_id",
    "step",
    "region",
    "n_points",
    *(f"mse_{c}" for c in EFFECT_CHANNELS),
    "n_unseen",
    "unseen_mse",
    "routed_n_points",
    "routed_mse",
    *(f"routed_mse_{c}" for c in EFFECT_CHANNELS),
    "floor_mse",
    *(f"floor_mse_{c}" for c in EFFECT_CHANNELS),
)

# What a reader of the experiment folder needs of each table (the writer writes the full
# lists above): ``grid`` is inferred from the runs when absent, the engine's parameters
# (theta, K, kappa) and ``n_train`` are kept for the record.
RUN_COLUMNS_REQUIRED: tuple[str, ...] = tuple(
    c for c in RUN_COLUMNS if c not in ("grid", "theta", "K", "kappa")
)
STEP_COLUMNS_REQUIRED: tuple[str, ...] = tuple(c for c in STEP_COLUMNS if c != "n_train")
