"""Offline tools that write the MJCF and check it against OpenSim.

Nothing in the runtime (model, muscle, contact, physics, env, the learners) imports this
package: they read the committed ``assets/gait14dof22musc.xml`` and
:mod:`mjx_posture.sim.model_facts`. The tools depend on the runtime, never the other way.

The MJCF generator (``python -m mjx_posture.build_model``):

- :mod:`.osim_kinematics`: OpenSim's kinematics of the model in NumPy, the exact
  reference (the fits use it, the tests compare the MJCF against it);
- :mod:`.fit`: the hinge knee and the fixed sites that replace conditional and moving
  path points, fitted to that reference;
- :mod:`.mjcf`: writes the MJCF text;
- :mod:`.build_model`: the command line (write, ``--check``, ``--report``).

The validation against the real OpenSim (``python -m mjx_posture.validate``, the
``validate`` extra; it writes ``docs/model_validation.md``):

- :mod:`.opensim_ref`: OpenSim's model, queried and simulated as osim-rl does
  (``opensim`` is imported lazily);
- :mod:`.check_static`: mass and centre of mass, muscle paths, the muscle model;
- :mod:`.check_dynamics`: forward simulations from the same start, and the fit of
  MuJoCo's soft-contact parameters to them;
- :mod:`.report`: the report's Markdown, figures and JSON, and its fixed prose;
- :mod:`.validate`: the command line.

``mjx_posture/build_model.py`` and ``mjx_posture/validate.py`` only forward to the
command lines here, so that the documented ``python -m`` commands stay as they are.
"""
