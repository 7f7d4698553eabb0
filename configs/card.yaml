# fcvp-rl card: rewrite the generated part of a figure folder's card.md (tables, numbers,
# comparisons) from its metrics.json; the hand-written discussion below the marker stays.
#   fcvp-rl card folder=results/figure_cpu readme=README.md
defaults:
  - override hydra/job_logging: stdout  # no card.log in the folder it runs from
  - _self_
folder: null              # a folder written by fcvp-rl figure
readme: null              # also rewrite this file's generated copy of the tables (README.md)
hydra:
  output_subdir: null     # writes into `folder` only
  run:
    dir: .
