# configs/cpu_anchor_iterative_refined.yaml (the paper's iterative and iterative refined
# agents at the anchored recipe, at the 2-core CPU's scale) trained the way issue 12's
# item 4 asks to go past the paper: under incline randomisation. Every training episode
# tilts the floor forward and sideways, each angle drawn from U[-7.5, 7.5] deg (the
# evaluation's incline protocol draws N(mu, 2.5 deg), mu in {-2.5, 0, 2.5}, one axis at a
# time; the oblique one U(-2.5, 2.5) on both), with the paper's sin(theta)/2 drop offset
# (env.incline_offset). Everything else is the paper-exact CPU config's, start and anchor
# (pretrained:clone_es) included, so the two compare one change at a time.
#   python -m mjx_posture.train --config cpu_anchor_iterative_refined_incline --seeds 3 --out runs/c_iterative_incline
name: cpu_anchor_iterative_refined_incline
base: cpu_anchor_iterative_refined
env:
  incline_forward_deg: {uniform: [-7.5, 7.5]}
  incline_lateral_deg: {uniform: [-7.5, 7.5]}
