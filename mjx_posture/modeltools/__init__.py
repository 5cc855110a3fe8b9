"""Offline tools that write the MJCF and check it against OpenSim.

Nothing in the runtime (model, muscle, contact, physics, env, the learners) imports this
package: they read the committed ``assets/gait14dof22musc.xml`` and
:mod:`mjx_posture.model_facts`. The tools depend on the runtime, never the other way.

The MJCF generator (``python -m mjx_posture.build_model``):

- :mod:`.osim_kinematics`: OpenSim's kinematics of the model in NumPy, the exact
  reference (the fits use it, the tests compare the MJCF against it);
- :mod:`.fit`: the hinge knee and the fixed sites that replace conditional and moving
  path points, fitted to that reference;
- :mod:`.mjcf`: writes the MJCF text;
- :mod:`.build_model`: the command line (write, ``--check``, ``--report``).

- :mod:`.opensim_ref`: the real OpenSim (``validate`` extra, imported lazily).
"""
