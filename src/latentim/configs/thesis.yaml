# Paper scale: the thesis's values. Every default of the config models is the thesis's,
# so this file only names the sections; `latentim config show thesis` prints every value.
seed: 0
iac: {}
tabletop: {}
representation: {}
exploration: {}
