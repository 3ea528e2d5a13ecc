# The small default that `latentim demo` runs end to end in minutes.
# Every key not given here keeps its thesis value (see thesis.yaml).
# One section per pipeline stage; each stage shrinks only its own sizes.
seed: 0

iac:
  # the thesis's world and IAC parameters; fewer seeds, iterations and test exemplars
  n_seeds: 4
  n_iterations: 3000
  training_sizes: [1000, 2000, 3000]
  n_test_sets: 3
  test_set_size: 1000

tabletop:
  # the thesis's world moved by the floating hand (faster than the UR10 arm);
  # 3 objects x 3 apertures x 32 = 288 interactions
  carrier: floating
  collection:
    n_per_combination: 32
    chunk_size: 32
    n_jobs: 2

representation:
  # 288 interactions: more passes over fewer images, half of them for the VAE
  autoencoder:
    epochs: 60
    batch_size: 32
  vae:
    train_fraction: 0.5
    epochs: 100
  regions:
    elbow_max: 12

exploration:
  # 100 steps instead of 400 and 2-3 runs per grid cell: the full pipeline in about a minute.
  steps: 100
  grids:
    fig8_2: {methods: [latent, effect, state, action, random], runs: 3}
    table8_1: {methods: [latent, effect, random], epsilons: [0.0, 0.5, 0.7, 1.0], runs: 2}
    # 288 interactions are too few for 6-7 effect regions (the GMM leaves some empty)
    table8_2: {methods: [latent, effect, random], region_counts: [2, 3, 4, 5], runs: 2}
    strategies: {methods: [latent], strategies: [ime, fc, sgs], runs: 2}
    # not the thesis's, and not run by `latentim demo` (docs/preregistration.md §4): its
    # variants are fitted with --set 'representation.regions.effect_space_variants=[effect_position,effect_rotation]'
    effect_spaces: {methods: [effect, effect_position, effect_rotation], runs: 3}
    # not the thesis's, and not run by `latentim demo` either (docs/teachers.md):
    # `latentim explore --grid teachers`
    teachers: {methods: [latent], strategies: [ime, fc, sgs, exp3, exp3s, alp_greedy, alp_prop, riac, viac, peiac, alp_gmm], runs: 2}
