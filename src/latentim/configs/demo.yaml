# The small default that `latentim demo` runs end to end in minutes.
# Every key not given here keeps its thesis value (see thesis.yaml).
# One section per pipeline stage; each stage shrinks only its own sizes.
seed: 0

iac:
  {}

tabletop:
  # the same world as the thesis; 3 objects x 3 apertures x 32 = 288 interactions
  collection:
    n_per_combination: 32
    chunk_size: 32
    n_jobs: 2

representation:
  {}

exploration:
  {}
