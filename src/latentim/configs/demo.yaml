# The small default that `latentim demo` runs end to end in minutes.
# Every key not given here keeps its thesis value (see thesis.yaml).
# One section per pipeline stage; each stage shrinks only its own sizes.
seed: 0

iac:
  {}

tabletop:
  {}

representation:
  {}

exploration:
  {}
