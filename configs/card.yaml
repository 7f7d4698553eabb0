# fcvp-rl card: rewrite a results folder's card.md from its data: the generated part of its
# kind (a figure or study, a head or force-model run, diagnostics, an action-gap folder, a
# folder of several commands), then its card.template.md rendered (docs/templates.md); with
# readme=, also the README's blocks for the folder (its tables, its readme.template.md).
#   fcvp-rl card folder=results/figure_cpu readme=README.md
defaults:
  - override hydra/job_logging: stdout  # no card.log in the folder it runs from
  - _self_
folder: null              # a results folder (fcvp-rl figure's, a published training run, ...)
readme: null              # also rewrite this file's blocks for the folder (README.md)
hydra:
  output_subdir: null     # writes into `folder` only
  run:
    dir: .
