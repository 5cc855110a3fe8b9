# configs/cpu_anchor_iterative_refined.yaml (the paper's iterative and iterative refined
# agents at the anchored recipe, at the 2-core CPU's scale) with the per-muscle
# coordinator, one of issue 12's item-4 changes: a softmax over the 8 sub-policies for
# each of the 22 muscles (8 x 22 weights) instead of one shared weight per sub-policy, so
# the coordinator-only refinement can mix sub-policies muscle by muscle. The clone it
# starts from (pretrained:clone_es) has the shared coordinator; its last layer is
# repeated for every muscle (networks.per_muscle_coordinator), so training starts from
# the same actions. Everything else is the paper-exact CPU config's, so the two compare
# one change at a time.
#   python -m mjx_posture.train --config cpu_anchor_iterative_refined_permuscle --seeds 3 --out runs/c_iterative_permuscle
name: cpu_anchor_iterative_refined_permuscle
base: cpu_anchor_iterative_refined
network:
  per_muscle_coordination: true
