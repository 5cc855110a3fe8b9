# configs/cpu_anchor_iterative_refined.yaml (the paper's iterative and iterative refined
# agents at the anchored recipe, at the 2-core CPU's scale) with more sub-policy cycles,
# one of issue 12's item-4 changes: the iterative stage hands training to the next
# sub-policy every 250 gradient updates instead of 750, so in the stage's 6,250 updates
# each of the 8 gets three turns (3.1 cycles) instead of one. Everything else is the
# paper-exact CPU config's, so the two compare one change at a time.
#   python -m mjx_posture.train --config cpu_anchor_iterative_refined_cycles --seeds 3 --out runs/c_iterative_cycles
name: cpu_anchor_iterative_refined_cycles
base: cpu_anchor_iterative_refined
stages:
  1: {cycle_every: 250}
