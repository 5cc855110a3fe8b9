"""The learners: DDPG with the paper's modular actor, and the ES, imitation and PPO peers.

DDPG, from the parts up:

- :mod:`.networks` (actor and critic), :mod:`.replay` (the device-side buffer),
  :mod:`.schedule` (stages as data, freezing as masks), :mod:`.ddpg` (the masked update)
  and :mod:`.flat` (how an update holds the networks: trees, or one vector each);
- :mod:`.learner_state` (the whole state as one named pytree) and :mod:`.learner` (one
  compiled chunk of training, the stage machine inside it);
- :mod:`.diagnostics` (what ``metrics.csv`` reports of a chunk);
- the host runner: :mod:`.trainer`, with :mod:`.trainer_report` (rows, progress) and
  :mod:`.trainer_checkpoints`; :mod:`.checkpoint` reads and writes any run's
  checkpoints. ``python -m mjx_posture.train`` is its command line.

The other learners: :mod:`.controllers` (hand-structured feedback) tuned by :mod:`.es`;
:mod:`.imitation` (DAgger into the modular actor, DDPG's warm start); :mod:`.ppo` on
:mod:`.brax_env` (the optional ``brax`` extra), with Brax's MLP policy or the paper's actor
(:mod:`.ppo_actor`).
"""
