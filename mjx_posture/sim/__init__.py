"""The simulation: the osim-rl ``gait14dof22musc`` model and the drop-test task on MJX.

From the bottom up:

- :mod:`.model_facts`: the published model's numbers (bodies, joints, muscles, contact);
- :mod:`.model`: the committed MJCF, as a MuJoCo and an MJX model with names resolved;
- :mod:`.kinematics`: the joint tree's kinematics and tendon paths, unrolled;
- :mod:`.muscle`: Thelen-2003 muscles; :mod:`.contact`: Hunt-Crossley feet;
- :mod:`.physics`: one physics step and a control step of several;
- :mod:`.observation`, :mod:`.scenario`: what an agent sees, and each env's test
  conditions (drop, incline, noise); :mod:`.estimation`: the pose fitted to a noisy
  observation (the env's ``obs_estimator`` option);
- :mod:`.env`: the standing task (``make_env``, the paper's reward and termination);
- :mod:`.rollouts`: the one fixed-length batched rollout; :mod:`.episodes`: episodes
  run to their first fall (every standing measure);
- :mod:`.toy_env`: a tiny task with the env's interface, for testing learners.

Nothing here knows about learning: :mod:`mjx_posture.learn` and :mod:`mjx_posture.eval`
build on it.
"""
